"""How fast the dashboard answers, on a generated 200-component product.

    .venv/bin/python benchmarks/app_latency.py [--components 200] [--repeat 5] [--no-browser]
        [--watch-only] [--busy-only]

Part 1 times every interaction other than training, as the page does it
(pure functions plus the JSON a figure is sent as), and whole page reruns
under Streamlit's AppTest. Target: under 1 s each.

Part 2 measures, in a real browser (Debian's chromium through Playwright,
skipped when missing), how often the Plan page updates during training: a
probe reads the progress line every 20 ms and records each change, and the figures
are the intervals between changes. Target: at least twice a second
(two updates or more per second, median interval at most 0.5 s; the p95 and
the worst interval are printed too).

Part 3 measures what watching costs: the same training (the electric meter,
300 episodes, no exact optimum) run on the same server once with its Plan
page open and redrawing, once with the browser on another page (the job
runs unwatched), alternately, ``--watch-repeat`` times each. The figure is
the ratio of the training's own wall time (the plan's ``wall_seconds``)
watched / unwatched, medians over the repeats. Target: at most 1.20. Early
stopping ends a meter run after some 40 episodes (1-3 s), so that the figure
is mostly the start of a run; ``--watch-components 100`` runs part 3 on a
generated product instead (some 30-40 episodes of a fraction of a second).

Part 4 (issue 16) measures whether the dashboard stays responsive while a
large product trains: a generated ``--busy-components`` (500) product is
uploaded on the Product page in the browser, its training started on the
Plan page, and meanwhile, in that same browser session, the benchmark
switches pages (Plan -> History -> Plan) and moves the economic importance
slider (until the donut shows the new value), ``--busy-repeat`` times each,
timing each page update; the Plan page's progress line is counted too. Then
the run is stopped. Target: at least two page updates a second (median time
of an update at most 0.5 s, and the progress line changing twice a second).

The machine's load average is printed first and last: other work on the two
cores slows training and stretches the intervals.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hrc_core.dashboard import plots  # noqa: E402
from hrc_core.dashboard.app_state import ProductSlot, kpi_cards, kpi_table, reopen_run, run_rows  # noqa: E402
from hrc_core.cell import Cell  # noqa: E402
from hrc_core.generate import generate_product_csv  # noqa: E402
from hrc_core.dashboard.jobs import RunResult, copilot_plan, exact_optimum, store_run_result  # noqa: E402
from hrc_core.dashboard.report import html_report  # noqa: E402
from hrc_core.rewards import PillarWeights  # noqa: E402
from hrc_core.settings import CellSettings  # noqa: E402
from hrc_core.store import RunStore  # noqa: E402
from hrc_core.training import TrainingSettings, train, trained_plan  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def timed(fn, repeat: int) -> tuple[float, float]:
    """Median and worst wall time of ``fn()`` over ``repeat`` calls, in seconds."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), max(times)


def row(name: str, med: float, worst: float, limit: float = 1.0) -> bool:
    ok = worst < limit
    print(f"  {name:<52} median {med * 1000:8.1f} ms   worst {worst * 1000:8.1f} ms   {'ok' if ok else 'SLOW'}")
    return ok


# ---------------------------------------------------------------- part 1
def interactions(n: int, repeat: int, db_url: str) -> bool:
    data = generate_product_csv(n, seed=0)
    print(f"\nPart 1: interactions on a generated {n}-component product ({len(data):,} bytes), "
          f"{repeat} repeats")
    ok = True
    slot = ProductSlot()
    ok &= row("load and validate (upload)", *timed(lambda: ProductSlot().open(data, "gen", "upload"), repeat))
    slot.open(data, "gen", "upload")
    product = slot.product
    for colour in ("level", "difficulty"):
        ok &= row(f"product graph, by {colour} (build + JSON)",
                  *timed(lambda: plots.product_graph_figure(product, colour).to_json(), repeat))

    def edit():
        s = ProductSlot()
        s.open(data, "gen", "upload")
        t = s.base_table.copy()
        t.loc[5, "weight"] = "3"
        assert s.apply_edits(t) == []
        t.loc[7, "weight"] = "heavy"
        assert s.apply_edits(t)
    ok &= row("edit: one valid and one invalid change, validated", *timed(edit, repeat))
    ok &= row("donut (build + JSON)", *timed(lambda: plots.pillar_donut(PillarWeights(70, 20, 40)).to_json(),
                                               repeat))

    cell = Cell(product, CellSettings())
    trained, result = train(cell, TrainingSettings(episodes=2))
    plan = trained_plan(trained, result)
    cop = copilot_plan(cell)
    run = RunResult(product, data, cell.settings, trained.settings, plan, trained.to_bytes(), cop,
                    exact_optimum(cell, 0))
    kpis = run.kpis_by_plan()

    def results():
        plots.gantt_figure(plan, product, "Learned plan").to_json()
        plots.gantt_figure(cop, product, "Copilot alone").to_json()
        kpi_cards(plan.kpis, cop.kpis)
        kpi_table(kpis)
        plots.kpi_comparison_figure(kpis).to_json()
        plots.plan_reward_curves(plan).to_json()
    ok &= row(f"Gantt x2, KPI cards and table, comparison, curves ({len(plan.attempts)} attempts)",
              *timed(results, repeat))
    ok &= row("download: plan CSV", *timed(lambda: plan.to_csv(product), repeat))
    ok &= row("download: plan JSON", *timed(plan.to_json, repeat))
    ok &= row("download: HTML report (plotly inlined)", *timed(lambda: html_report(plan, product, kpis), repeat))
    ok &= row("download: trained agents", *timed(trained.to_bytes, repeat))

    store = RunStore(db_url)
    for _ in range(50):
        store_run_result(store, run)
    ok &= row("store one finished run (commit)", *timed(lambda: store_run_result(store, run), repeat))
    ok &= row(f"history: list {store.count()} runs as a table", *timed(lambda: run_rows(store.list_runs()), repeat))
    rid = store.list_runs()[0].id
    ok &= row("history: reopen one run", *timed(lambda: reopen_run(store.get_run(rid)), repeat))
    ok &= page_reruns(data, repeat, db_url)
    return ok


def page_reruns(data: bytes, repeat: int, db_url: str) -> bool:
    """Whole script runs of each page under AppTest, with the 200-component product loaded."""
    from streamlit.testing.v1 import AppTest
    os.environ["HRC_DATABASE_URL"] = db_url
    ok = True
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=60).run()
    at.switch_page("pages/1_Product.py").run()
    at.file_uploader(key="upload").upload("generated.csv", data, "text/csv").run()
    assert not at.exception and at.session_state["hrc"].product.product.n > 100
    ok &= row("page rerun: Product (table, problems, graph)", *timed(at.run, repeat))
    at.switch_page("pages/2_Plan.py").run()
    ok &= row("page rerun: Plan, before training (e.g. a slider moved)",
              *timed(lambda: at.slider(key="economic").set_value(at.slider(key="economic").value % 100 + 1).run(),
                     repeat))
    at.number_input(key="episodes").set_value(2)
    at.number_input(key="exact_seconds").set_value(0.0)
    at.button(key="train").click().run()
    while at.session_state["hrc"].job is not None:
        time.sleep(0.2)
        at.run()
    assert at.session_state["hrc"].result is not None and not at.exception
    ok &= row("page rerun: Plan with the result (Gantt, KPIs, downloads)", *timed(at.run, repeat))
    at.switch_page("pages/3_History.py").run()
    ok &= row("page rerun: History (list, one run open)", *timed(at.run, repeat))
    at.segmented_control(key="history_view").set_value("Compare two runs").run()
    ok &= row("page rerun: History (list, two runs compared)", *timed(at.run, repeat))
    return ok


# ---------------------------------------------------------------- part 2
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


OBSERVER = """() => {
  // poll the progress line every 20 ms (textContent forces no layout, so the probe costs nothing);
  // installed twice, one probe, or changes would count twice
  if (window.__probe) clearInterval(window.__probe);
  window.__updates = [];
  let last = null;
  window.__probe = setInterval(() => {
    const el = document.querySelector('[data-testid="stProgress"]');
    const t = el ? el.textContent : null;
    if (t && t !== last) { window.__updates.push(performance.now()); last = t; }
  }, 20);
}"""


@contextlib.contextmanager
def streamlit_server(db_url: str):
    """``streamlit run app.py`` on a free local port with this run history; yields its URL once healthy."""
    port = _free_port()
    env = dict(os.environ, HRC_DATABASE_URL=db_url)
    proc = subprocess.Popen([sys.executable, "-m", "streamlit", "run", "app.py", "--server.port", str(port),
                             "--server.address", "127.0.0.1", "--server.headless", "true"], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 60
        while True:
            try:
                urllib.request.urlopen(f"{url}/_stcore/health", timeout=2).close()
                break
            except OSError:
                if time.time() > deadline or proc.poll() is not None:
                    raise RuntimeError("streamlit did not start")
                time.sleep(0.3)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


def browser_updates(n: int, episodes_big: int, db_url: str) -> bool:
    print("\nPart 2: page updates during training, in chromium")
    if not os.path.exists(CHROMIUM):
        print("  chromium is not installed (apt-get install chromium): skipped")
        return True
    from playwright.sync_api import sync_playwright
    ok = True
    with streamlit_server(db_url) as url, tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        gen = Path(tmp) / f"generated-{n}.csv"
        gen.write_bytes(generate_product_csv(n, seed=0))
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        for label, path, episodes in ((f"generated {n} components", gen, episodes_big),
                                      ("electric meter, 35 components", None, 300)):
            ok &= _one_run(browser, url, label, path, episodes)
        browser.close()
    return ok


def _one_run(browser, url: str, label: str, path: Path | None, episodes: int) -> bool:
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.goto(f"{url}/Product")
    page.get_by_role("heading", name="Product", exact=True).wait_for(timeout=30_000)
    if path is not None:
        page.locator('[data-testid="stFileUploader"] input[type="file"]').set_input_files(str(path))
        page.get_by_text(f"{path.stem} is valid").wait_for(timeout=30_000)
    page.locator('[data-testid="stSidebarNavLink"]', has_text="Plan").click()
    page.get_by_role("heading", name="Plan", exact=True).wait_for(timeout=30_000)
    page.get_by_text("More settings").click()
    box = page.locator('input[type="number"][aria-label="Training episodes"]')
    box.fill(str(episodes))
    box.press("Enter")
    time.sleep(1.5)
    page.evaluate(OBSERVER)
    t0 = time.perf_counter()
    page.get_by_role("button", name="Train and plan").click()
    page.get_by_text("KPIs of the learned plan").wait_for(timeout=600_000)
    wall = time.perf_counter() - t0
    stamps = page.evaluate("() => window.__updates")
    page.close()
    gaps = [(b - a) / 1000 for a, b in zip(stamps, stamps[1:])]
    if len(gaps) < 3:
        print(f"  {label}: too few updates seen ({len(stamps)})")
        return False
    gaps.sort()
    p95 = gaps[int(0.95 * (len(gaps) - 1))]
    rate = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1000)
    ok = rate >= 2.0 and statistics.median(gaps) <= 0.5
    print(f"  {label}, {episodes} episodes ({wall:.1f} s to the result): {len(stamps)} updates, "
          f"{rate:.2f} per second; interval median {statistics.median(gaps):.3f} s, p95 {p95:.3f} s, "
          f"worst {gaps[-1]:.3f} s   {'ok' if ok else 'SLOW'}")
    return ok


WALL = __import__("re").compile(r"trained for (\d+) episodes in ([0-9.]+) s")


def _plan_settings(page, episodes: int) -> None:
    page.get_by_text("More settings").click()
    for label, value in (("Training episodes", str(episodes)), ("Exact optimum: time limit (s)", "0.00")):
        box = page.locator(f'input[type="number"][aria-label="{label}"]')
        box.fill(value)
        box.press("Enter")
        time.sleep(0.8)


def _trained_seconds(page) -> float:
    page.get_by_text("KPIs of the learned plan").wait_for(timeout=600_000)
    text = page.get_by_text("trained for").first.inner_text()
    return float(WALL.search(text).group(2))


def _watch_once(browser, url: str, store: RunStore, episodes: int, watched: bool,
                product: Path | None = None) -> float:
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    if product is not None:      # a new browser session: upload the product first
        page.goto(f"{url}/Product")
        page.get_by_role("heading", name="Product", exact=True).wait_for(timeout=120_000)
        page.locator('[data-testid="stFileUploader"] input[type="file"]').set_input_files(str(product))
        page.get_by_text(f"{product.stem} is valid").wait_for(timeout=120_000)
        page.locator('[data-testid="stSidebarNavLink"]', has_text="Plan").click()
    else:
        page.goto(f"{url}/Plan")
    page.get_by_role("heading", name="Plan", exact=True).wait_for(timeout=120_000)   # the first load imports torch
    _plan_settings(page, episodes)
    before = store.count()
    page.get_by_role("button", name="Train and plan").click()
    page.get_by_text(f"of {episodes}").first.wait_for(timeout=60_000)
    if not watched:          # another page: nothing redraws until the run is stored
        page.locator('[data-testid="stSidebarNavLink"]', has_text="History").click()
        page.get_by_role("heading", name="History", exact=True).wait_for(timeout=30_000)
        deadline = time.time() + 600
        while store.count() == before and time.time() < deadline:
            time.sleep(0.5)
        page.locator('[data-testid="stSidebarNavLink"]', has_text="Plan").click()
        page.get_by_role("heading", name="Plan", exact=True).wait_for(timeout=30_000)
    seconds = _trained_seconds(page)
    page.close()
    return seconds


def watching_cost(episodes: int, repeat: int, db_url: str, components: int = 0) -> bool:
    what = f"a generated {components}-component product" if components else "electric meter"
    print(f"\nPart 3: what watching costs ({what}, {episodes} episodes, {repeat} runs each way)")
    if not os.path.exists(CHROMIUM):
        print("  chromium is not installed (apt-get install chromium): skipped")
        return True
    from playwright.sync_api import sync_playwright
    watched, unwatched = [], []
    store = RunStore(db_url)
    with streamlit_server(db_url) as url, tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        product = None
        if components:
            product = Path(tmp) / f"generated-{components}.csv"
            product.write_bytes(generate_product_csv(components, seed=0))
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        for _ in range(repeat):
            unwatched.append(_watch_once(browser, url, store, episodes, False, product))
            watched.append(_watch_once(browser, url, store, episodes, True, product))
        browser.close()
    ratio = statistics.median(watched) / statistics.median(unwatched)
    ok = ratio <= 1.20
    print(f"  training wall time, unwatched: {', '.join(f'{x:.1f}' for x in unwatched)} s; "
          f"watched: {', '.join(f'{x:.1f}' for x in watched)} s")
    print(f"  watched / unwatched (medians): {ratio:.2f}   {'ok' if ok else 'SLOW'} (target <= 1.20)")
    return ok


BUSY_OBSERVER = OBSERVER   # part 3's probe (installed once per window of measurement)


DONUT = """() => { const d = Array.from(document.querySelectorAll('.js-plotly-plot'))
  .find(d => d.data && d.data.length && d.data[0].type === 'pie');
  return d ? d.data[0].values.join(',') : null; }"""


def _heading(page, name: str, timeout=60_000) -> None:
    page.get_by_role("heading", name=name, exact=True).wait_for(timeout=timeout)


def _switch(page, name: str) -> float:
    t = time.perf_counter()
    page.locator('[data-testid="stSidebarNavLink"]', has_text=name).click()
    _heading(page, name)
    return time.perf_counter() - t


def _slide(page) -> float:
    before = page.evaluate(DONUT)
    thumb = page.locator('input[type="range"][aria-label="Economic importance"]')
    thumb.focus()
    t = time.perf_counter()
    thumb.press("ArrowLeft" if int(thumb.input_value()) > 50 else "ArrowRight")
    deadline = time.time() + 60
    while page.evaluate(DONUT) == before and time.time() < deadline:
        time.sleep(0.01)
    return time.perf_counter() - t


def _spread(name: str, xs: list[float]) -> str:
    xs = sorted(xs)
    return (f"{name}: {len(xs)} updates, median {statistics.median(xs):.2f} s, "
            f"p95 {xs[int(0.95 * (len(xs) - 1))]:.2f} s, worst {xs[-1]:.2f} s")


STOP_CLICK = """() => { const b = [...document.querySelectorAll('button')]
    .find(x => x.innerText.includes('Stop training')); if (b) b.click(); return !!b; }"""


def busy_dashboard(n: int, episodes: int, repeat: int, db_url: str) -> bool:
    print(f"\nPart 4: page updates while a generated {n}-component product trains ({episodes} episodes "
          f"asked, stopped after the measurement), {repeat} rounds, in chromium")
    if not os.path.exists(CHROMIUM):
        print("  chromium is not installed (apt-get install chromium): skipped")
        return True
    from playwright.sync_api import sync_playwright
    with streamlit_server(db_url) as url, tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        gen = Path(tmp) / f"generated-{n}.csv"
        gen.write_bytes(generate_product_csv(n, seed=0))
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(f"{url}/Product")
        _heading(page, "Product", 120_000)
        page.locator('[data-testid="stFileUploader"] input[type="file"]').set_input_files(str(gen))
        page.get_by_text(f"{gen.stem} is valid").wait_for(timeout=120_000)
        _switch(page, "Plan")
        _plan_settings(page, episodes)
        page.get_by_role("button", name="Train and plan").click()
        page.get_by_text(f"of {episodes}").first.wait_for(timeout=120_000)
        page.evaluate(BUSY_OBSERVER)
        time.sleep(10.0)                                  # the progress line alone, watched, from the start
        first = page.evaluate("() => window.__updates")
        switches, slides = [], []
        for _ in range(repeat):
            switches.append(_switch(page, "History"))
            switches.append(_switch(page, "Plan"))
            time.sleep(0.5)
            slides.append(_slide(page))
        page.evaluate(BUSY_OBSERVER)
        time.sleep(10.0)                                  # and again, the run well under way
        later = page.evaluate("() => window.__updates")
        still = page.get_by_text(f"of {episodes}").count() > 0
        if still:   # a click in the page itself: the fragment redraws the button every 0.4 s, and a
            # Playwright click can find it detached again and again
            page.evaluate(STOP_CLICK)
        page.get_by_text("KPIs of the learned plan").wait_for(timeout=600_000)
        browser.close()
    ok = still
    for when, stamps in (("the first 10 s", first), ("10 s after the interactions", later)):
        rate = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1000) if len(stamps) > 2 else 0.0
        ok &= rate >= 2.0
        print(f"  progress line while watched, {when}: {len(stamps)} changes, {rate:.2f} per second   "
              f"{'ok' if rate >= 2.0 else 'SLOW'}")
    for name, xs in (("page switch (Plan <-> History)", switches), ("slider moved, donut redrawn", slides)):
        good = statistics.median(xs) <= 0.5
        ok &= good
        print(f"  {_spread(name, xs)}; {1 / statistics.median(xs):.2f} per second   {'ok' if good else 'SLOW'}")
    if not still:
        print("  the training ended before the measurement did: ask for more --busy-episodes")
    print(f"  target: >= 2 page updates a second while the {n}-component product trains")
    return ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--components", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--episodes", type=int, default=20, help="training episodes of the browser run (default 20)")
    ap.add_argument("--no-browser", action="store_true", help="skip part 2")
    ap.add_argument("--browser-only", action="store_true", help="skip part 1")
    ap.add_argument("--watch-only", action="store_true", help="only part 3")
    ap.add_argument("--watch-repeat", type=int, default=3, help="runs each way in part 3 (default 3)")
    ap.add_argument("--watch-episodes", type=int, default=300)
    ap.add_argument("--watch-components", type=int, default=0,
                    help="part 3 on a generated product of this size instead of the electric meter (longer runs)")
    ap.add_argument("--busy-only", action="store_true", help="only part 4")
    ap.add_argument("--busy-components", type=int, default=500)
    ap.add_argument("--busy-episodes", type=int, default=300, help="asked of part 4's run (it is stopped)")
    ap.add_argument("--busy-repeat", type=int, default=10)
    args = ap.parse_args()
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        url = f"sqlite:///{Path(tmp) / 'bench.sqlite'}"
        only = args.browser_only or args.watch_only or args.busy_only
        ok = True if only else interactions(args.components, args.repeat, url)
        if not args.no_browser and not (args.watch_only or args.busy_only):
            ok &= browser_updates(args.components, args.episodes, url)
        if not args.no_browser and not args.busy_only:
            ok &= watching_cost(args.watch_episodes, args.watch_repeat, url, args.watch_components)
        if not args.no_browser and not args.watch_only:
            ok &= busy_dashboard(args.busy_components, args.busy_episodes, args.busy_repeat, url)
    print(f"\nload average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print("all within target" if ok else "SOME FIGURES MISS THE TARGET")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
