"""Makes examples/phone/IMG_0001.jpg, the README's phone-photo example: the example scene
(examples/scene/color.png, rendered by `msos synth`) as a phone stores a photo taken in
landscape with the phone turned: the pixels turned 90° counter-clockwise, EXIF Orientation 6
(turn 90° clockwise to view), and the focal length as FocalLengthIn35mmFilm, 31 mm: on the
640x480 image that is f = 31 · hypot(640, 480) / hypot(36, 24) = 573.2 px, within 1 % of the
scene's K.json (577.5 px), so the EXIF run must give the K.json run's poses with depths scaled
by 573.2 / 577.5. JPEG quality 95. Needs Pillow (the training venv has it).

    .venv/bin/python scripts/make_phone_example.py
"""
from pathlib import Path

from PIL import Image

EXIF_IFD = 0x8769
root = Path(__file__).resolve().parent.parent
upright = Image.open(root / "examples" / "scene" / "color.png").convert("RGB")
stored = upright.transpose(Image.Transpose.ROTATE_90)  # counter-clockwise: viewing turns it back
exif = Image.Exif()
exif[0x0112] = 6  # Orientation: rotate 90° clockwise to view
exif[0x010F] = "msos"  # Make
exif[0x0110] = "example scene"  # Model
exif.get_ifd(EXIF_IFD)[0xA405] = 31  # FocalLengthIn35mmFilm, mm
out = root / "examples" / "phone" / "IMG_0001.jpg"
stored.save(out, quality=95, exif=exif.tobytes())
print(f"wrote {out} ({stored.width}x{stored.height} stored, {upright.width}x{upright.height} upright)")
