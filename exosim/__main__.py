"""``python -m exosim`` is the same as the ``exosim`` console script."""

from exosim.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
