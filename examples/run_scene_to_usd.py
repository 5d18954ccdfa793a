"""Run a scene from Python and write its frames to USD: the API behind ``wsph run``.

    python examples/run_scene_to_usd.py --scene shock-tube --particles 400 --out tube.usdc
"""

import argparse

from wsph import scenes
from wsph.simulation import run_scene


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="shock-tube", choices=scenes.names())
    parser.add_argument("--particles", type=int, default=400)
    parser.add_argument("--out", default="scene.usdc")
    parser.add_argument("--fps", type=float, default=50.0)
    parser.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    args = parser.parse_args(argv)
    scene = scenes.get(args.scene)(particles=args.particles)
    result = run_scene(scene, args.scene, out=args.out, fps=args.fps, device=args.device, progress=False)
    print(f"wrote {args.out}: {result.frames} frames; {result.summary()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
