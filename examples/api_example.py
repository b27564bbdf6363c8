"""Using choreo from Python: one song, three styles, a style mix, and a rendered video.

    python examples/api_example.py examples/song.wav out/
"""

import sys
from pathlib import Path

import choreo

song = Path(sys.argv[1] if len(sys.argv) > 1 else "examples/song.wav")
out = Path(sys.argv[2] if len(sys.argv) > 2 else "out")
out.mkdir(parents=True, exist_ok=True)

model = choreo.load_model()  # the shipped default, sha256-checked
music = choreo.load_music(song)  # extract the music features once, reuse them for every style
for style in ["locking", "popping", "anime"]:
    dance = choreo.generate(song, style=style, model=model, seed=0, music=music)
    dance.save(out / f"{song.stem}.{style}.npy", force=True)
    print(f"{style}: {dance.seconds:.1f} s, {dance.poses.shape}")

blend = choreo.generate(song, style=[("popping", 0.7), ("locking", 0.3)], model=model, seed=0, music=music)
choreo.render(blend, out / f"{song.stem}.blend.mp4", music=song, force=True)
print(f"rendered {out / (song.stem + '.blend.mp4')}")
