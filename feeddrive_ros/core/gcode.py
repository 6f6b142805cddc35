"""RS274/NGC part programs: the subset a 2-axis (XY) contouring job needs.

Supported (LinuxCNC's RS274/NGC semantics):

* motion ``G0`` (rapid), ``G1`` (feed), ``G2``/``G3`` (CW/CCW arcs) with ``I``/``J``
  (centre, incremental by default, ``G90.1`` absolute / ``G91.1`` incremental) or ``R``
  (radius: ``R > 0`` the short arc <= 180 deg, ``R < 0`` the long one); a G2/G3 without
  an end point (or ending at its start) with ``I``/``J`` is a full circle;
* ``G17`` (XY plane), ``G20``/``G21`` (inch / mm), ``G90``/``G91`` (absolute /
  incremental), ``G61`` (exact stop) and ``G64`` with or without ``P`` (blend tolerance),
  ``G94`` with ``F`` (units per minute); ``G40``, ``G49``, ``G80`` are accepted as the
  no-op cancels they are here;
* modal motion: a line of only ``X.. Y..`` (or ``R.. X.. Y..``, ``I.. J..``) repeats the
  last motion; ``N`` line numbers; ``( )`` and ``;`` comments; ``%`` delimiters;
  ``M2``/``M30`` end the program (later lines are not read);
* ``Z`` and the other axis words (``A B C U V W``) are ignored with a warning on a
  G0/G1 (the table has two axes).

Everything else is refused with ``file:line:column`` and the word: cutter compensation
(G41/G42), O-word subroutines, ``#`` parameters, canned cycles (G73, G76, G81-G89),
other planes, helical arcs (a Z word on G2/G3), other feed modes, any other G/M code or
letter. An arc whose end point is off its circle (LinuxCNC's rule: the radii to start
and end differ by more than 0.5 mm, or by more than 0.005 mm and 0.1 %) or whose R
cannot reach its end point is refused naming its line. The whole text is read and
checked before a :class:`Program` is returned, so nothing is half-run.

Units of a :class:`Program`: m, m/s (SI); default modes at the start: G17 G21 G90
G91.1 G94 G61 (exact stop until a G64 asks for blending).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field

import numpy as np

LINE, ARC = 0, 1

#: one word (letter + number), a ( ) comment, a ; comment, or any other character
_TOKEN = re.compile(r'\s*(?:([A-Za-z])\s*([-+]?(?:\d+\.?\d*|\.\d+))|(\([^()]*\))|(;.*)|(\S))')
#: a line of plain words only (most lines of a long program): one findall, no per-token dispatch
_PLAIN = re.compile(r'(?:\s*[A-Za-z]\s*[-+]?(?:\d+\.?\d*|\.\d+))+\s*')
_WORD = re.compile(r'([A-Za-z])\s*([-+]?(?:\d+\.?\d*|\.\d+))')
_NUM = r'[ \t]*([-+]?(?:\d+\.?\d*|\.\d+))[ \t]*'
#: the canonical order of a CAM line: [G0-G3] [X] [Y] [I] [J] [R] [F]
_CANON = re.compile(r'[ \t]*(?:[Gg]0*([0-3])(?:\.0*)?(?![.\d])[ \t]*)?' + ''.join(
    f'(?:[{c}{c.lower()}]{_NUM})?' for c in 'XYIJRF'))

#: G codes (x10) by modal group
_MOTION = {0: 'G0', 10: 'G1', 20: 'G2', 30: 'G3'}
_MODAL = {170: 'plane', 200: 'units', 210: 'units', 900: 'distance', 910: 'distance',
          901: 'arc_distance', 911: 'arc_distance', 610: 'path', 640: 'path', 940: 'feed_mode',
          400: 'cutter', 490: 'tool_length', 800: 'motion_cancel'}
_REFUSED_G = {410: 'cutter compensation is not supported', 420: 'cutter compensation is '
              'not supported', 411: 'cutter compensation is not supported',
              421: 'cutter compensation is not supported',
              180: 'only the XY plane (G17) is supported', 190: 'only the XY plane (G17) is '
              'supported', 171: 'only the XY plane (G17) is supported',
              930: 'only units-per-minute feed (G94) is supported',
              950: 'only units-per-minute feed (G94) is supported',
              611: 'only G61 and G64 path control are supported'}
_CYCLES = {730, 760} | set(range(810, 900, 10))
_OTHER_AXES = set('ZABCUVW')
_ALLOWED = set('GMXYIJRFPN') | _OTHER_AXES

#: arc end-point tolerance (LinuxCNC): radii differ by > 0.5 mm, or by > 0.005 mm and 0.1 %
ARC_TOL_ABS = 0.5e-3
ARC_TOL_MIN = 0.005e-3
ARC_TOL_REL = 1e-3

UNIT = {200: 0.0254, 210: 0.001}          # G20 inch, G21 mm -> m


class GCodeError(ValueError):
    """A program outside the subset or malformed: ``file:line:column: word: reason``."""

    def __init__(self, source: str, line: int, column: int, word: str, reason: str) -> None:
        self.source, self.line, self.column, self.word, self.reason = (
            source, line, column, word, reason)
        super().__init__(f'{source}:{line}:{column}: {word}: {reason}' if word else
                         f'{source}:{line}:{column}: {reason}')

    def __reduce__(self):
        return (type(self), (self.source, self.line, self.column, self.word, self.reason))


@dataclass
class Program:
    """A checked program: its moves as arrays (one row per segment), SI units.

    Attributes
    ----------
    kind : ndarray of int8, (n,)
        :data:`LINE` or :data:`ARC`.
    p0, p1 : ndarray, (n, 2)
        Start and end points [m].
    center : ndarray, (n, 2)
        Arc centre [m] (NaN for lines).
    radius, phi0, sweep : ndarray, (n,)
        Arc radius [m], start angle and signed sweep [rad] (> 0 CCW); 0 for lines.
    feed : ndarray, (n,)
        Programmed feed [m/s]; NaN for a rapid (G0: at the axis limits).
    blend : ndarray, (n,)
        Path control at the segment's end: NaN = exact stop (G61), inf = G64 without P,
        else the G64 P tolerance [m].
    line : ndarray of int, (n,)
        Source line number of each segment.
    start : ndarray, (2,)
        Where the program starts (the current point before the first move) [m].
    warnings : list of str
        ``file:line:column`` notes about ignored words.
    """

    source: str
    kind: np.ndarray
    p0: np.ndarray
    p1: np.ndarray
    center: np.ndarray
    radius: np.ndarray
    phi0: np.ndarray
    sweep: np.ndarray
    feed: np.ndarray
    blend: np.ndarray
    line: np.ndarray
    start: np.ndarray
    warnings: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    @property
    def rapid(self) -> np.ndarray:
        return np.isnan(self.feed)

    @property
    def length(self) -> np.ndarray:
        """Arc length of each segment [m]."""
        chord = np.hypot(*(self.p1 - self.p0).T)
        return np.where(self.kind == ARC, np.abs(self.sweep) * self.radius, chord)

    def transformed(self, scale: float = 1.0, offset=(0.0, 0.0)) -> 'Program':
        """The program with every point ``scale * p + offset`` (feeds unchanged)."""
        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f'scale: must be > 0 (got {scale!r})')
        off = np.asarray(offset, dtype=float).reshape(2)
        if not np.all(np.isfinite(off)):
            raise ValueError(f'offset: must be finite (got {off.tolist()})')
        return Program(self.source, self.kind, scale * self.p0 + off, scale * self.p1 + off,
                       scale * self.center + off, scale * self.radius, self.phi0, self.sweep,
                       self.feed, np.where(np.isfinite(self.blend), scale * self.blend,
                                           self.blend),
                       self.line, scale * self.start + off, list(self.warnings))

    def points(self, per_arc_rad: float = math.radians(2.0)) -> np.ndarray:
        """The programmed path as a dense polyline (arcs cut every ``per_arc_rad``) [m]."""
        out = [self.p0[:1]]
        for k in range(len(self)):
            if self.kind[k] == ARC:
                n = max(2, int(math.ceil(abs(self.sweep[k]) / per_arc_rad)) + 1)
                a = self.phi0[k] + np.linspace(0, self.sweep[k], n)[1:]
                out.append(self.center[k] + self.radius[k] * np.stack([np.cos(a), np.sin(a)], 1))
            else:
                out.append(self.p1[k:k + 1])
        return np.concatenate(out)


class _Reader:
    def __init__(self, source: str) -> None:
        self.source = source
        self.units = 0.001
        self.absolute = True
        self.arc_absolute = False
        self.motion: int | None = None
        self.feed = 0.0                     # m/s
        self.blend = math.nan               # G61
        self.pos = [0.0, 0.0]
        self.rows: list[tuple] = []
        self.warnings: list[str] = []
        self.warned: set[str] = set()

    def error(self, lineno, col, word, reason):
        return GCodeError(self.source, lineno, col, word, reason)

    def words(self, lineno: int, raw: str):
        """(letter, value, column, text) of each word of a line; comments dropped."""
        if _PLAIN.fullmatch(raw):
            out = []
            for m in _WORD.finditer(raw):
                out.append((m.group(1).upper(), m.group(2), m.start() + 1, m.group(0)))
            return out
        out = []
        for m in _TOKEN.finditer(raw):
            letter, num, _paren, _semi, other = m.groups()
            if letter is not None:
                if letter in 'Oo':
                    raise self.error(lineno, m.start(1) + 1, m.group(0).strip(),
                                     'O-word subroutines are not supported')
                out.append((letter.upper(), num, m.start(1) + 1, m.group(0).strip()))
            elif other is not None:
                col = m.start(5) + 1
                if other == '#':
                    raise self.error(lineno, col, '#', 'parameters (#) are not supported')
                if other == '(':
                    raise self.error(lineno, col, '(', 'comment not closed (or nested)')
                if other == '/':
                    raise self.error(lineno, col, '/', 'block delete is not supported')
                if other == '%':
                    raise self.error(lineno, col, '%', 'a % delimiter must be alone on its line')
                if other.isalpha():
                    nxt = raw[m.end(5):].lstrip()
                    if nxt.startswith('#'):
                        raise self.error(lineno, len(raw) - len(nxt) + 1, '#',
                                         'parameters (#) are not supported')
                    if other.upper() == 'O':
                        raise self.error(lineno, col, raw[m.start(5):].split()[0],
                                         'O-word subroutines are not supported')
                    raise self.error(lineno, col, other, 'word has no number')
                raise self.error(lineno, col, other, 'unexpected character')
        return out

    def line(self, lineno: int, raw: str) -> bool:
        """Execute one line; False after M2/M30."""
        m = _CANON.fullmatch(raw)
        if m is not None:
            try:
                return self._canonical_line(lineno, m.groups())
            except GCodeError:
                return self._line(lineno, raw)      # names the column and the word
        if _PLAIN.fullmatch(raw):
            fast = _simple(_WORD.findall(raw))
            if fast is not None:
                try:
                    return self._simple_line(lineno, *fast)
                except GCodeError:
                    pass            # the general path below names the column and the word
        return self._line(lineno, raw)

    def _canonical_line(self, lineno: int, groups) -> bool:
        """``[G0-3] [X] [Y] [I] [J] [R] [F]`` in this order (what CAM systems write): a
        straight move goes to the rows without building the general path's tables."""
        g, xs, ys, i_s, js, rs, fs = groups
        if fs is not None:
            f = float(fs)
            if f < 0:
                raise self.error(lineno, 0, 'F', 'feed rate must be >= 0')
            self.feed = f * self.units / 60.0
        if g is not None:
            self.motion = int(g) * 10
        if xs is None and ys is None and i_s is None and js is None and rs is None:
            return True
        code = self.motion
        if code is None:
            raise self.error(lineno, 0, '', 'no motion mode (G0-G3) is active')
        if code in (0, 10) and i_s is None and js is None and rs is None:
            u = self.units
            x0, y0 = self.pos
            if self.absolute:
                x1 = float(xs) * u if xs is not None else x0
                y1 = float(ys) * u if ys is not None else y0
            else:
                x1 = x0 + float(xs) * u if xs is not None else x0
                y1 = y0 + float(ys) * u if ys is not None else y0
            if code == 10 and self.feed <= 0:
                raise self.error(lineno, 0, 'G1', 'feed rate F is not set (or 0)')
            if x1 != x0 or y1 != y0:
                self.rows.append((LINE, x0, y0, x1, y1, math.nan, math.nan, 0.0, 0.0, 0.0,
                                  math.nan if code == 0 else self.feed, self.blend, lineno))
                self.pos = [x1, y1]
            return True
        vals = {k: (float(v), 0, '') for k, v in zip('XYIJR', (xs, ys, i_s, js, rs))
                if v is not None}
        self.move(lineno, vals, (code, 0, ''))
        return True

    def _simple_line(self, lineno: int, motion, vals) -> bool:
        """A line of at most one G0-G3 and X Y I J R F words (most lines of a long
        program), executed without the general path's bookkeeping of columns."""
        if 'F' in vals:
            f = vals['F'][0]
            if f < 0:
                raise self.error(lineno, 0, 'F', 'feed rate must be >= 0')
            self.feed = f * self.units / 60.0
        if motion is not None:
            self.motion = motion
        if len(vals) > ('F' in vals):
            if self.motion is None:
                raise self.error(lineno, 0, '', 'no motion mode (G0-G3) is active')
            self.move(lineno, vals, (self.motion, 0, ''))
        return True

    def _line(self, lineno: int, raw: str) -> bool:
        ws = self.words(lineno, raw)
        if not ws:
            return True
        gs, ms, vals = [], [], {}
        for letter, num, col, text in ws:
            if letter not in _ALLOWED:
                if letter == 'O':
                    raise self.error(lineno, col, text, 'O-word subroutines are not supported')
                raise self.error(lineno, col, text, 'word is not supported')
            if letter == 'G':
                gs.append((round(float(num) * 10), col, text))
            elif letter == 'M':
                if float(num) not in (2.0, 30.0):
                    raise self.error(lineno, col, text, 'M code is not supported')
                ms.append((float(num), col, text))
            elif letter == 'N':
                continue
            else:
                if letter in vals:
                    raise self.error(lineno, col, text, f'{letter} appears twice on the line')
                vals[letter] = (float(num), col, text)
        motion, groups = None, {}
        for code, col, text in gs:
            if code in _MOTION:
                if motion is not None:
                    raise self.error(lineno, col, text, 'two motion codes on one line')
                motion = (code, col, text)
            elif code in _MODAL:
                g = _MODAL[code]
                if g in groups:
                    raise self.error(lineno, col, text, f'two {g} codes on one line')
                groups[g] = code
            elif code in _REFUSED_G:
                raise self.error(lineno, col, text, _REFUSED_G[code])
            elif code in _CYCLES:
                raise self.error(lineno, col, text, 'canned cycles are not supported')
            else:
                raise self.error(lineno, col, text, 'G code is not supported')
        end = False
        for code, col, text in ms:
            if code in (2.0, 30.0):
                end = True
            else:
                raise self.error(lineno, col, text, 'M code is not supported')
        if 'units' in groups:
            self.units = UNIT[groups['units']]
        u = self.units
        if 'F' in vals:
            f, col, text = vals['F']
            if f < 0:
                raise self.error(lineno, col, text, 'feed rate must be >= 0')
            self.feed = f * u / 60.0
        if 'path' in groups:
            if groups['path'] == 610:
                self.blend = math.nan
            else:
                self.blend = vals['P'][0] * u if 'P' in vals else math.inf
                if 'P' in vals and vals['P'][0] < 0:
                    raise self.error(lineno, vals['P'][1], vals['P'][2],
                                     'blend tolerance must be >= 0')
        if 'P' in vals and groups.get('path') != 640:
            raise self.error(lineno, vals['P'][1], vals['P'][2], 'P is only supported with G64')
        if 'distance' in groups:
            self.absolute = groups['distance'] == 900
        if 'arc_distance' in groups:
            self.arc_absolute = groups['arc_distance'] == 901
        if motion is not None:
            self.motion = motion[0]
        geo = [k for k in ('X', 'Y', 'I', 'J', 'R') if k in vals]
        for k in sorted(set(vals) & _OTHER_AXES):
            _, col, text = vals[k]
            if self.motion in (20, 30) and geo:
                raise self.error(lineno, col, text, 'helical arcs (an axis beyond the XY '
                                 'plane on G2/G3) are not supported')
            msg = f'{self.source}:{lineno}:{col}: {text}: ignored (the table has X and Y only)'
            self.warnings.append(msg)
        if geo and self.motion is None:
            _, col, text = vals[geo[0]]
            raise self.error(lineno, col, text, 'no motion mode (G0-G3) is active')
        if geo or (motion is not None and motion[0] in (20, 30) and
                   any(k in vals for k in ('I', 'J'))):
            self.move(lineno, vals, motion or (self.motion, vals[geo[0]][1], vals[geo[0]][2]))
        return not end

    def move(self, lineno, vals, motion) -> None:
        code, mcol, mtext = motion
        u = self.units
        x0, y0 = self.pos
        if self.absolute:
            x1 = vals['X'][0] * u if 'X' in vals else x0
            y1 = vals['Y'][0] * u if 'Y' in vals else y0
        else:
            x1 = x0 + (vals['X'][0] * u if 'X' in vals else 0.0)
            y1 = y0 + (vals['Y'][0] * u if 'Y' in vals else 0.0)
        if code in (0, 10):
            for k in ('I', 'J', 'R'):
                if k in vals:
                    raise self.error(lineno, vals[k][1], vals[k][2],
                                     f'{k} is only used with G2/G3')
        if code != 0 and self.feed <= 0:
            raise self.error(lineno, mcol, mtext, 'feed rate F is not set (or 0)')
        feed = math.nan if code == 0 else self.feed
        if code in (0, 10):
            if x1 == x0 and y1 == y0:
                return                                  # no motion
            self.rows.append((LINE, x0, y0, x1, y1, math.nan, math.nan, 0.0, 0.0, 0.0, feed,
                              self.blend, lineno))
        else:
            row = self.arc(lineno, vals, code == 30, x0, y0, x1, y1, feed, (mcol, mtext))
            self.rows.append(row)
            x1, y1 = row[3], row[4]
        self.pos = [x1, y1]

    def arc(self, lineno, vals, ccw, x0, y0, x1, y1, feed, where):
        u = self.units
        if 'R' in vals and ('I' in vals or 'J' in vals):
            k = 'I' if 'I' in vals else 'J'
            raise self.error(lineno, vals[k][1], vals[k][2], 'use either I/J or R, not both')
        dx, dy = x1 - x0, y1 - y0
        d = math.hypot(dx, dy)
        if d <= 1e-12:                  # the end at the start (to round-off): a full circle
            x1, y1, dx, dy, d = x0, y0, 0.0, 0.0, 0.0
        if 'R' in vals:
            r, col, text = vals['R']
            r *= u
            if d == 0:
                raise self.error(lineno, col, text, 'an R arc cannot be a full circle '
                                 '(end point = start point); use I/J')
            if r == 0:
                raise self.error(lineno, col, text, 'radius must not be 0')
            h2 = r * r - 0.25 * d * d
            if h2 < 0:
                if 0.5 * d - abs(r) > 1e-9 * max(1.0, d) + 1e-12:
                    raise self.error(lineno, col, text, f'R cannot reach the end point: '
                                     f'|R| = {abs(r) * 1e3:.6g} mm < half the chord '
                                     f'{0.5 * d * 1e3:.6g} mm')
                h2 = 0.0
            h = math.sqrt(h2)
            sign = 1.0 if ccw == (r > 0) else -1.0       # centre left of the chord or right
            cx = 0.5 * (x0 + x1) - sign * h * dy / d
            cy = 0.5 * (y0 + y1) + sign * h * dx / d
        else:
            if 'I' not in vals and 'J' not in vals:
                raise self.error(lineno, where[0], where[1], 'an arc needs I/J or R')
            i = vals['I'][0] * u if 'I' in vals else 0.0
            j = vals['J'][0] * u if 'J' in vals else 0.0
            cx, cy = (i, j) if self.arc_absolute else (x0 + i, y0 + j)
            r0 = math.hypot(x0 - cx, y0 - cy)
            key = 'I' if 'I' in vals else 'J'
            if r0 == 0:
                raise self.error(lineno, vals[key][1], vals[key][2], 'arc radius is 0')
            if d > 0:
                r1 = math.hypot(x1 - cx, y1 - cy)
                diff = abs(r1 - r0)
                if diff > ARC_TOL_ABS or (diff > ARC_TOL_MIN and diff > ARC_TOL_REL * r0):
                    raise self.error(lineno, where[0], where[1],
                                     f'arc end point is not on its circle: radius '
                                     f'{r0 * 1e3:.6g} mm to the start, {r1 * 1e3:.6g} mm to '
                                     'the end')
                # the centre moved onto the chord's bisector: the arc passes exactly through
                # both points (at most the tolerance above from the programmed centre)
                mx, my = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
                nx, ny = -dy / d, dx / d
                t = (cx - mx) * nx + (cy - my) * ny
                cx, cy = mx + t * nx, my + t * ny
        r = math.hypot(x0 - cx, y0 - cy)
        a0 = math.atan2(y0 - cy, x0 - cx)
        if d == 0:
            sweep = 2 * math.pi
        else:
            sweep = (math.atan2(y1 - cy, x1 - cx) - a0) % (2 * math.pi)
            if sweep == 0:
                sweep = 2 * math.pi
        if not ccw:
            sweep = sweep - 2 * math.pi if d > 0 else -2 * math.pi
            if sweep == 0:
                sweep = -2 * math.pi
        return (ARC, x0, y0, x1, y1, cx, cy, r, a0, sweep, feed, self.blend, lineno)


_SIMPLE = frozenset('XYIJRF')


def _simple(ws):
    """(motion code x10 or None, {letter: (value, 0, '')}) of a simple line, else None."""
    vals, motion = {}, None
    for letter, num in ws:
        if letter in 'Gg':
            c = float(num)
            if motion is not None or c not in (0.0, 1.0, 2.0, 3.0):
                return None
            motion = int(c) * 10
        else:
            up = letter.upper()
            if up not in _SIMPLE or up in vals:
                return None
            vals[up] = (float(num), 0, '')
    return motion, vals


def parse(text: str, source: str = '<program>', start=(0.0, 0.0)) -> Program:
    """Read and check a whole program; raise :class:`GCodeError` at the first problem.

    ``start`` [m] is the current point before the first move (an incremental first move
    or an arc's centre are relative to it).
    """
    rd = _Reader(source)
    rd.pos = [float(start[0]), float(start[1])]
    lines = text.splitlines()
    percent = None                      # line of an opening %
    ended = False
    last = 0
    for lineno, raw in enumerate(lines, 1):
        last = lineno
        s = raw.strip()
        if s.startswith('%'):
            if s != '%' and not s.startswith('%('):
                raise rd.error(lineno, raw.index('%') + 1, '%',
                               'a % delimiter must be alone on its line')
            if percent is None and not rd.rows and not ended:
                percent = lineno
                continue
            ended = True
            break
        if not s:
            continue
        if not rd.line(lineno, raw):
            ended = True
            break
    if percent is not None and not ended:
        raise rd.error(last, 1, '%', f'the program opened with % on line {percent} has no '
                       'closing %')
    n = len(rd.rows)
    a = np.array(rd.rows, dtype=float).reshape(n, 13)
    return Program(source, a[:, 0].astype(np.int8), a[:, 1:3].copy(), a[:, 3:5].copy(),
                   a[:, 5:7].copy(), a[:, 7].copy(), a[:, 8].copy(), a[:, 9].copy(),
                   a[:, 10].copy(), a[:, 11].copy(), a[:, 12].astype(np.int64),
                   np.array(start, dtype=float), rd.warnings)


def read(path: str | os.PathLike, start=(0.0, 0.0)) -> Program:
    """:func:`parse` of a file; an unreadable file is a :class:`GCodeError` at 0:0."""
    try:
        with open(path, encoding='utf-8', errors='strict') as fh:
            text = fh.read()
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) else f'not UTF-8 text ({exc.reason})'
        raise GCodeError(str(path), 0, 0, '', f'cannot be read: {reason}') from None
    return parse(text, str(path), start)


__all__ = ['ARC', 'GCodeError', 'LINE', 'Program', 'parse', 'read']
