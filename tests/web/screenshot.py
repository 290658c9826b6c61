"""Write the dashboard screenshot for the docs: ``python3 -m tests.web.screenshot [OUT.png]``.

Flies the fake simulator (hover at 10 m, yaw step at 10 s) in light wind and turbulence,
gives it a gust at 13 s, and shoots the page at 19 s of simulation time. Default output:
docs/img/dashboard.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tests.web.browser import browser_missing, chromium_page, wait_sim_time
from tests.web.fakesim import TIMEOUT_FACTOR, SimThread

DEFAULT_OUT = Path(__file__).resolve().parents[2] / "docs" / "img" / "dashboard.png"
SCENE = {"SIM_WIND_SPD": 4.0, "SIM_WIND_DIR": 300.0, "SIM_WIND_TURB": 2.0}
GUST_AT_S, SHOOT_AT_S = 13.0, 19.0


def shoot(out: Path) -> Path:
    """Run the scene and save the screenshot at ``out``."""
    with SimThread(speed=1.0) as st:
        for name, value in SCENE.items():
            st.call(st.sim.set_param, name, value)
        with chromium_page() as page:
            page.goto(st.url)
            wait_sim_time(page, GUST_AT_S, 60 * TIMEOUT_FACTOR)
            page.click("#gust")
            wait_sim_time(page, SHOOT_AT_S, 60 * TIMEOUT_FACTOR)
            page.wait_for_timeout(200)
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out))
            if page.errors:
                raise RuntimeError(f"page errors: {page.errors}")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args()
    missing = browser_missing()
    if missing:
        raise SystemExit(missing)
    print(shoot(args.out))


if __name__ == "__main__":
    main()
