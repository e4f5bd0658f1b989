"""The learner's speed: CPU seconds of the paper run and of a large circle swap.

Two measurements, each in its own process (so that start-up imports count where they should):

* the paper scenario, ``mtepp run models/paper_three_robots.xml --seed 0``: wall and CPU seconds
  of the whole command, start-up included;
* an ``N``-robot antipodal swap on a circle (generated into a temporary folder, 65 m between
  neighbouring starts, wind (2, 2) m/s, ``r_s = 30`` m), run for ``--duration`` seconds: CPU
  seconds of the whole command.

CPU time (user + system of the child) is the number to compare on a loaded machine; wall time is
printed too.

Examples
--------
python bench/learner_speed.py                       # paper run and N = 64 for 120 s
python bench/learner_speed.py --robots 16 --duration 60
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def circle_swap(n_robots: int, path: Path, *, spacing: float = 65.0) -> Path:
    """Write an ``n_robots`` antipodal swap on a circle to ``path`` (MJCF) and return it."""
    radius = max(150.0, n_robots * spacing / (2 * math.pi))
    sites, bodies, motors = [], [], []
    for k in range(n_robots):
        angle = 2 * math.pi * k / n_robots
        x, y = radius * math.cos(angle), radius * math.sin(angle)
        name = f"robot_{k + 1}"
        sites.append(f'    <site name="goal_{k + 1}" pos="{-x:.3f} {-y:.3f} 0"/>')
        bodies.append(
            f'    <body name="{name}" pos="{x:.3f} {y:.3f} 0">\n'
            f'      <joint name="{name}_x" axis="1 0 0"/>\n'
            f'      <joint name="{name}_y" axis="0 1 0"/>\n'
            f'      <geom name="{name}"/>\n'
            "    </body>"
        )
        motors.append(
            f'    <motor name="{name}_ux" joint="{name}_x"/>\n'
            f'    <motor name="{name}_uy" joint="{name}_y"/>'
        )
    size = radius + 50
    newline = "\n"
    path.write_text(
        f"""<mujoco model="circle_swap_{n_robots}">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>
  <custom>
    <numeric name="mtepp_rho" data="1"/>
    <numeric name="mtepp_beta" data="1"/>
    <numeric name="mtepp_safety_distance" data="30"/>
    <numeric name="mtepp_repulsor_kappa" data="0.95 0.2"/>
    <numeric name="mtepp_repulsor_delta" data="1"/>
    <numeric name="mtepp_energy_weight" data="1"/>
    <text name="mtepp_wind" data="constant:2,2"/>
  </custom>
  <default>
    <joint type="slide" limited="false"/>
    <geom type="sphere" size="2" mass="1" contype="0" conaffinity="0"/>
    <motor ctrlrange="-1 1" gear="1"/>
    <site type="cylinder" size="1.5 0.05" group="1"/>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="{size:.0f} {size:.0f} 0.1" pos="0 0 -2"/>
{newline.join(sites)}
{newline.join(bodies)}
  </worldbody>
  <actuator>
{newline.join(motors)}
  </actuator>
</mujoco>
"""
    )
    return path


def timed(argv: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds (user + system) of ``mtepp ARGV`` in a child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "harness.cli", *argv],
        check=False,
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    if done.returncode != 0:
        raise SystemExit(f"mtepp {' '.join(argv)} failed ({done.returncode}): {done.stderr}")
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv: list[str] | None = None) -> int:
    """Print the two measurements."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robots", type=int, default=64, help="robots of the circle swap")
    parser.add_argument("--duration", type=float, default=120.0, help="s of the circle swap")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    wall, cpu = timed(["run", "models/paper_three_robots.xml", "--seed", str(args.seed)])
    print(f"paper scenario, whole command: wall {wall:.2f} s, CPU {cpu:.2f} s")
    with tempfile.TemporaryDirectory() as folder:
        path = circle_swap(args.robots, Path(folder) / f"circle_{args.robots}.xml")
        run = ["run", str(path), "--seed", str(args.seed), "--duration", f"{args.duration:g}"]
        wall, cpu = timed(run)
    label = f"circle swap, {args.robots} robots, {args.duration:g} s"
    print(f"{label}: wall {wall:.2f} s, CPU {cpu:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
