"""The page in a real browser (Debian's chromium, headless, under Playwright).

It opens the page, sees the charts update, changes parameters both ways, presses the gust
button and sees the gust in the telemetry and the response, pauses, fails a rotor, downloads
a CSV, and saves a screenshot in the test's tmp_path. With three vehicles: the selector lists
them, switching changes what is plotted, the map draws each one, the wind goes to all.
"""

import pytest

from tests.web.browser import browser_missing, chromium_page, sim_time, wait_sim_time
from tests.web.fakesim import TIMEOUT_FACTOR, SimThread

MISSING = browser_missing()
pytestmark = pytest.mark.skipif(MISSING is not None, reason=MISSING or "")
T = 20 * TIMEOUT_FACTOR

CHART_STATE = """() => {
  const s = window.mavhexa;
  return {redraws: s.redraws, charts: s.charts.length,
          points: s.charts.map((c) => c.u.data[0].length),
          xmax: Math.max(...s.charts.map((c) => c.u.scales.x.max))};
}"""

# what the page holds after time t: the gust's trace in the telemetry and in the response
GUST_TRACE = """(t) => {
  const f = window.mavhexa.frames.filter((x) => x.time_s >= t);
  const max = (g) => Math.max(...f.map(g));
  return {n: f.length,
          force_e_n: max((x) => x.dist_force_ned_n[1]),
          acc_e: max((x) => x.dist_acc_ned_m_s2[1]),
          acc_est_e: max((x) => x.dist_acc_est_ned_m_s2[1]),
          pos_e_m: max((x) => Math.abs(x.pos_ned_m[1])),
          roll_rad: max((x) => Math.abs(x.att_rad[0]))};
}"""


def text(page, selector: str) -> str:
    return page.inner_text(selector).strip()


def test_page_plots_live_and_a_gust_shows_in_telemetry_and_response(tmp_path):
    with SimThread(speed=1.0) as st, chromium_page(T) as page:
        page.goto(st.url)
        page.wait_for_function("() => window.mavhexa.received > 25", timeout=T * 1000)
        assert text(page, "#h-link") == "● live"
        assert text(page, "#h-mode") == "GUIDED" and text(page, "#h-armed") == "ARMED"
        assert text(page, "#h-landed") == "FLYING" and "V" in text(page, "#h-battery-text")
        assert text(page, "#h-gcs") == "no GCS"

        # the charts update
        first = page.evaluate(CHART_STATE)
        page.wait_for_timeout(1000)
        later = page.evaluate(CHART_STATE)
        assert later["charts"] == 13 and page.locator(".chart canvas").count() == 13
        assert later["redraws"] > first["redraws"] + 5
        assert later["xmax"] > first["xmax"] + 0.5
        assert min(later["points"]) > min(first["points"]) > 0

        # parameters both ways: the page sets one; another source sets one and the page shows it
        page.eval_on_selector('[data-param="SIM_WIND_SPD"]',
                              'el => { el.value = "3"; el.dispatchEvent(new Event("change")); }')
        page.wait_for_function("() => window.mavhexa.params.SIM_WIND_SPD === 3", timeout=T * 1000)
        assert st.call(st.sim.get_param, "SIM_WIND_SPD") == 3.0
        assert st.call(st.sim.set_param, "SIM_WIND_TURB", 2.5) is None
        page.wait_for_function(
            "() => document.querySelector('[data-param=\"SIM_WIND_TURB\"]').value === '2.5'",
            timeout=T * 1000)

        # the gust: in the telemetry (truth and estimate) and in the response
        t_click = sim_time(page)
        page.click("#gust")  # default: 12 N east for 2 s
        wait_sim_time(page, t_click + 3.0, T)
        trace = page.evaluate(GUST_TRACE, t_click)
        assert trace["n"] > 100
        assert trace["force_e_n"] == pytest.approx(12.0, rel=0.05)
        assert trace["acc_e"] > 2.5 and trace["acc_est_e"] > 0.7 * trace["acc_e"]
        assert trace["pos_e_m"] > 0.02 and trace["roll_rad"] > 0.05
        assert "gust [0, 12, 0] N for 2 s" in text(page, "#log")
        page.screenshot(path=str(tmp_path / "dashboard.png"))
        assert (tmp_path / "dashboard.png").stat().st_size > 50_000

        # a rotor failure and pause/resume show in the header
        page.select_option("#fail-rotor", "2")
        page.wait_for_function("() => !document.getElementById('h-failed').hidden", timeout=T * 1000)
        assert text(page, "#h-failed") == "ROTOR 3 FAILED"
        page.click("#pause")
        page.wait_for_function("() => !document.getElementById('h-paused').hidden", timeout=T * 1000)
        assert st.sim.paused and text(page, "#pause") == "Resume"
        page.click("#pause")
        page.wait_for_function("() => document.getElementById('h-paused').hidden", timeout=T * 1000)

        # CSV of the last N seconds, from the page's own buffer
        page.fill("#csv-seconds", "2")
        with page.expect_download(timeout=T * 1000) as download:
            page.click("#csv")
        path = tmp_path / "last.csv"
        download.value.save_as(str(path))
        lines = path.read_text().splitlines()
        header = lines[0].split(",")
        assert header[:3] == ["seq", "time_s", "frame_rate_hz"] and "omega_rad_s[5]" in header
        assert 90 <= len(lines) - 1 <= 110  # 2 s at 50 Hz
        assert not page.errors, page.errors


# the newest altitude the page plots (m): the first chart's first series
PLOTTED_ALTITUDE = """() => {
  const d = window.mavhexa.charts[0].u.data[1];
  return d.length ? d[d.length - 1] : null;
}"""

# whether the map has painted at each vehicle's marker (canvas pixels are transparent elsewhere)
MARKERS_PAINTED = """() => {
  const canvas = document.getElementById("map"), dpr = window.devicePixelRatio || 1;
  const ctx = canvas.getContext("2d");
  return window.mavhexa.mapMarkers.map((m) =>
    ctx.getImageData(Math.round(m.x * dpr), Math.round(m.y * dpr), 1, 1).data[3] > 200);
}"""


def test_a_fleet_has_a_vehicle_selector_and_a_map_of_every_vehicle(tmp_path):
    with SimThread(count=3) as st, chromium_page(T) as page:
        page.goto(st.url)
        page.wait_for_function("() => window.mavhexa.mapDraws > 2 && window.mavhexa.received > 25",
                               timeout=T * 1000)
        assert page.is_visible("#vehicle") and page.is_visible("#map")
        assert page.eval_on_selector_all("#vehicle option", "os => os.map((o) => o.value)") == [
            "1", "2", "3"]
        assert page.input_value("#vehicle") == "1"
        assert page.evaluate(PLOTTED_ALTITUDE) == pytest.approx(10.0, abs=0.5)

        # the map draws every vehicle where it is: 6 m apart to the east, side by side
        markers = page.evaluate("window.mavhexa.mapMarkers")
        assert [m["sysid"] for m in markers] == [1, 2, 3]
        assert markers[0]["x"] < markers[1]["x"] < markers[2]["x"]
        assert markers[1]["x"] - markers[0]["x"] == pytest.approx(
            markers[2]["x"] - markers[1]["x"], rel=0.05)
        assert max(m["y"] for m in markers) - min(m["y"] for m in markers) < 2
        assert page.evaluate(MARKERS_PAINTED) == [True, True, True]
        assert page.evaluate("[...window.mavhexa.trails.values()].every((t) => t.length > 2)")

        # switching: the charts plot the other vehicle (vehicle 3 hovers 4 m higher)
        page.select_option("#vehicle", "3")
        page.wait_for_function("() => window.mavhexa.sysid === 3 && window.mavhexa.frames.length > 10",
                               timeout=T * 1000)
        page.wait_for_function("() => window.mavhexa.redraws > 0 && "
                               "window.mavhexa.charts[0].u.data[1].slice(-1)[0] > 13", timeout=T * 1000)
        assert page.evaluate(PLOTTED_ALTITUDE) == pytest.approx(14.0, abs=0.5)
        assert page.evaluate("window.mavhexa.frames.every((f) => f.sysid === 3)")

        # the wind on every vehicle at once, and a rotor failure on the vehicle watched only
        page.check("#wind-all")
        page.eval_on_selector('[data-param="SIM_WIND_SPD"]',
                              'el => { el.value = "4"; el.dispatchEvent(new Event("change")); }')
        page.wait_for_function("() => window.mavhexa.params.SIM_WIND_SPD === 4", timeout=T * 1000)
        assert st.call(lambda: [s.get_param("SIM_WIND_SPD") for s in st.sim.fleet]) == [4.0] * 3
        page.select_option("#fail-rotor", "1")
        page.wait_for_function("() => !document.getElementById('h-failed').hidden", timeout=T * 1000)
        assert [s.vehicle.failed for s in st.sim.fleet] == [frozenset(), frozenset(), {1}]

        # a click on the map selects the vehicle under it
        box, two = page.locator("#map").bounding_box(), page.evaluate("window.mavhexa.mapMarkers[1]")
        page.mouse.click(box["x"] + two["x"], box["y"] + two["y"])
        page.wait_for_function("() => window.mavhexa.sysid === 2", timeout=T * 1000)
        assert page.input_value("#vehicle") == "2"
        page.screenshot(path=str(tmp_path / "fleet.png"))
        assert not page.errors, page.errors
