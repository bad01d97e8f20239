"""Tuning variants of the CAD-program sheets: more program text around each screenshot.

`python tests/cad_tune/add_chrome.py SRC_DIR OUT_DIR [SEED]` copies every `*_cad.*` sheet of
SRC_DIR (made by generate.py) with a properties panel added on the right (a dozen or more rows
of "Field: value") and a menu row over the top, next to the same ground truth. Used to tune the
decoder's reading of screenshot text (a model tree beside a panel); never to measure it.
"""

from __future__ import annotations

import json
import random
import shutil
import sys
from pathlib import Path

from PIL import Image, ImageDraw, ImageFont

FONT = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"
MENU = "File Edit View Insert Format Tools Assemble Inspect Window Help".split()
PROPS = ["Properties", "Name: {n}", "Material: Aluminium 6061", "Mass: 0.254 kg",
         "Volume: 94.1 cm3", "Density: 2.70 g/cm3", "Surface area: 312.5 cm2",
         "Appearance: Default", "Visible: Yes", "Suppressed: No", "Fixed: No",
         "Center of mass", "X 12.40 mm", "Y -3.75 mm", "Z 41.02 mm", "Bounding box",
         "Length 120.0 mm", "Width 80.0 mm", "Height 15.0 mm", "Units: mm"]


def with_chrome(src: Path, out: Path, rng: random.Random) -> None:
    """One sheet with a properties panel on the right and a menu row over the top."""
    im = Image.open(src).convert("RGB")
    w, h = im.size
    big = Image.new("RGB", (w + int(w * 0.22), h), (238, 238, 240))
    big.paste(im, (0, 0))
    draw = ImageDraw.Draw(big)
    size = max(11, h // 60)
    font = ImageFont.truetype(FONT, size)
    draw.line([(w, 0), (w, h)], fill=(150, 150, 150), width=2)
    name = json.loads(src.with_suffix(".json").read_text())["components"][0].title()
    y = int(h * 0.1)
    for row in PROPS[:rng.randint(12, len(PROPS))]:
        draw.text((w + 10, y), row.format(n=name + "_01"), fill=(30, 30, 30), font=font)
        y += int(size * 1.7)
    x = 10
    for word in MENU:
        draw.text((x, 2), word, fill=(20, 20, 20), font=font)
        x += int(size * (len(word) * 0.7 + 1.5))
    stem = src.stem + "_chrome"
    big.save(out / (stem + ".png"))
    shutil.copy(src.with_suffix(".json"), out / (stem + ".json"))


def main() -> None:
    """Every CAD-program sheet of the source folder, with chrome, into the output folder."""
    rng = random.Random(int(sys.argv[3]) if len(sys.argv) > 3 else 0)
    out = Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    for src in sorted(Path(sys.argv[1]).glob("*_cad.*")):
        if src.suffix != ".json":
            with_chrome(src, out, rng)


if __name__ == "__main__":
    main()
