"""Publisher conflict checks: two tables meeting on one network without namespaces."""

from __future__ import annotations

from rclpy.node import Node


def publisher_conflict(node: Node, topic: str, own: bool) -> str | None:
    """A text naming the nodes that publish ``topic`` (fully qualified, after remapping)
    beside the one expected: ``own`` true if ``node`` itself is that publisher, else
    one publisher (a plant, a controller) is expected. None when there is no other.

    Two tables on one network without namespaces meet on the same topics; nothing else
    tells the controller that its samples come from two plants."""
    n = node.count_publishers(topic)
    if n <= 1:
        return None
    names = sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                   for i in node.get_publishers_info_by_topic(topic))
    if own and node.get_fully_qualified_name() in names:
        names.remove(node.get_fully_qualified_name())
        who = 'besides this node'
    else:
        who = 'where one is expected'
    if not names:
        return None
    return (f'{topic} has {n} publishers; {who}: {", ".join(names)} (two tables on one '
            'network? run each in its own namespace, with /clock remapped)')


def check_publishers(node: Node, checks, lockstep: bool) -> None:
    """Set ``node.conflict`` from :func:`publisher_conflict` over ``checks`` ((topic, own)
    pairs): the ERROR text, or None; each change is logged once."""
    texts = [t for t in (publisher_conflict(node, topic, own) for topic, own in checks) if t]
    conflict = '; '.join(texts) or None
    if conflict != node.conflict:
        if conflict:
            node.get_logger().error(conflict + (': not stepping (lockstep)' if lockstep else ''))
        else:
            node.get_logger().info('one publisher per topic again')
        node.conflict = conflict
