"""Makes the two colour inputs of tests/data/hostile/ that the `image` crate cannot write itself:
a palette (indexed) PNG and a CMYK JPEG, both 64x48 with the gradient of the tests' `Inputs`.

    python scripts/tests/make_hostile_images.py tests/data/hostile   (needs Pillow)
"""
import sys
from pathlib import Path

from PIL import Image

out = Path(sys.argv[1])
w, h = 64, 48
rgb = Image.new("RGB", (w, h))
px = rgb.load()
for y in range(h):
    for x in range(w):
        px[x, y] = ((x * 4) % 256, (y * 5) % 256, 90)
rgb.convert("P", palette=Image.Palette.ADAPTIVE, colors=16).save(out / "palette.png")
rgb.convert("CMYK").save(out / "cmyk.jpg", quality=90)
