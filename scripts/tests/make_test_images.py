"""Makes the test images that the `image` crate cannot write itself, all from the 64x48 gradient
of the tests' `common::Inputs` (needs Pillow):

tests/data/hostile/
- palette.png: an indexed-colour PNG (16-colour adaptive palette).
- cmyk.jpg: a CMYK JPEG (quality 90).

tests/data/exif/ (JPEGs at quality 95 with the tags a phone writes):
- phone_portrait.jpg: Orientation 6 (rotate 90° clockwise to view: upright it is 48x64) and
  FocalLengthIn35mmFilm 26 mm (a phone's main camera).
- focal_plane.jpg: Orientation 1, FocalLength 4.2 mm, FocalPlaneXResolution 1250 per cm
  (FocalPlaneResolutionUnit 3), PixelXDimension x PixelYDimension 128 x 96 (the image was
  halved since), no 35 mm equivalent.

    python scripts/tests/make_test_images.py tests/data
"""
import sys
from pathlib import Path

from PIL import Image

EXIF_IFD = 0x8769


def gradient() -> Image.Image:
    w, h = 64, 48
    rgb = Image.new("RGB", (w, h))
    px = rgb.load()
    for y in range(h):
        for x in range(w):
            px[x, y] = ((x * 4) % 256, (y * 5) % 256, 90)
    return rgb


def main() -> None:
    data = Path(sys.argv[1])
    rgb = gradient()
    rgb.convert("P", palette=Image.Palette.ADAPTIVE, colors=16).save(data / "hostile" / "palette.png")
    rgb.convert("CMYK").save(data / "hostile" / "cmyk.jpg", quality=90)

    exif = Image.Exif()
    exif[0x0112] = 6  # Orientation
    exif.get_ifd(EXIF_IFD)[0xA405] = 26  # FocalLengthIn35mmFilm
    rgb.save(data / "exif" / "phone_portrait.jpg", quality=95, exif=exif.tobytes())

    exif = Image.Exif()
    exif[0x0112] = 1
    ifd = exif.get_ifd(EXIF_IFD)
    ifd[0x920A] = 4.2  # FocalLength, mm
    ifd[0xA20E] = 1250.0  # FocalPlaneXResolution
    ifd[0xA210] = 3  # FocalPlaneResolutionUnit: cm
    ifd[0xA002] = 128  # PixelXDimension
    ifd[0xA003] = 96  # PixelYDimension
    rgb.save(data / "exif" / "focal_plane.jpg", quality=95, exif=exif.tobytes())


if __name__ == "__main__":
    main()
