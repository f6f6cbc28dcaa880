"""``python -m hyforce_mj.arm.native``: build the compiled arm step now and print its path."""

from __future__ import annotations

import sys

from hyforce_mj.arm import native


def main() -> int:
    try:
        path = native.build()
        native.load()
    except native.NativeUnavailable as e:
        print(f"hyforce-mj: native arm step unavailable: {e}", file=sys.stderr)
        return 1
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
