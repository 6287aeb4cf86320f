#!/usr/bin/env python3
"""Write fw_axes.h, the axis list of the PIL core (firmware/src/pil_core.c), from codegen's manifest.json.

    python3 firmware/tools/fw_axes.py build/fw/gen-float32/manifest.json build/fw/glue-float32/fw_axes.h

The header lists the axes in the manifest's order (its axes list, the design file's) as an X-macro,
``FW_AXES(X) X(ghv_lon, GHV_LON) X(ghv_lat, GHV_LAT)``, and the loop rate ``FW_RATE_HZ``. It is glue of the
firmware build, derived only from the manifest; the generated files themselves are not touched.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from generator import contract  # noqa: E402


def axes_of(manifest: dict, where: str = "manifest.json") -> list[tuple[str, str, str]]:
    """(axis name, prefix, header) in manifest order."""
    return [(a.name, a.prefix, a.header) for a in contract.parse(manifest, where).axes]


def render(manifest: dict, where: str = "manifest.json") -> str:
    rate = float(manifest["rate_hz"])
    if rate != int(rate) or rate <= 0:
        raise ValueError(f"rate_hz {rate} is not a positive whole number of Hz: SysTick needs an integer rate")
    axes = axes_of(manifest, where)
    items = " ".join(f"X({p}, {p.upper()})" for _, p, _ in axes)
    includes = "\n".join(f'#include "{header}"' for _, _, header in axes)
    forced = " (FORCED: " + "; ".join(manifest.get("warnings", [])) + ")" if manifest.get("forced") else ""
    forced = forced.replace("*/", "* /")  # the text goes into a C comment
    return (
        "/* Written by firmware/tools/fw_axes.py from manifest.json -- do not edit.\n"
        f" * Vehicle {manifest['vehicle']}, numeric {manifest['numeric']}, design sha256 {manifest['design_sha256']}"
        f"{forced}. */\n"
        "#ifndef FW_AXES_H\n#define FW_AXES_H\n\n"
        f"{includes}\n\n"
        f"#define FW_NUMERIC_{manifest['numeric'].upper()} 1\n"
        f"#define FW_RATE_HZ {int(rate)}u\n"
        f"#define FW_AXES(X) {items}\n\n"
        "#endif /* FW_AXES_H */\n"
    )


def main(argv: list[str]) -> int:
    if len(argv) != 3:
        print("usage: fw_axes.py MANIFEST OUT_HEADER", file=sys.stderr)
        return 2
    try:
        m = contract.read(argv[1])
        text = render(m.raw, m.path)
    except (contract.ManifestError, ValueError) as exc:
        print(f"fw_axes.py: {exc}", file=sys.stderr)
        return 2
    out = Path(argv[2])
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
