"""``python -m feeddrive_ros.campaign``, the contract's command line for
:mod:`feeddrive_ros.applications.campaign` (importing this name gives that module)."""

import sys

from feeddrive_ros.applications import campaign as _application

if __name__ == '__main__':
    raise SystemExit(_application.main())
sys.modules[__name__] = _application
