"""The synthetic source's ``twin`` and ``flood`` modes under the recorder's name (tests and the
recorder benchmark start it so): the same as ``python -m ttbi_io.synthetic twin|flood``.

    python -m ttbi_record.synthetic twin [--rate HZ] [--samples N] ...
    python -m ttbi_record.synthetic flood --rate MSG_PER_S --count N ...
"""

from __future__ import annotations

from ttbi_io.synthetic import main as _main


def main(argv=None) -> int:
    return _main(argv, prog="python -m ttbi_record.synthetic")


if __name__ == "__main__":
    raise SystemExit(main())
