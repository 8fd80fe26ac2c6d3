"""The viewer with a plan: the planned and the naive manoeuvre played side by side.

A plan directory (``plan.json`` and the two replays) is made once per module with the job
core on the small preset (about 2 s). The tests check that both replays are read (from the
directory, its ``plan.json`` and a service-like job list), that the platform attitude
series equal the rotation angle of the replays' quaternions computed here independently
(scipy's rotations), that a session shows two arms on one timeline with the Plan tab, that
a bad plan is reported with its path, and the command line's checks and exports.

Sessions are real Viser sessions: a minimal client opens the viewer's WebSocket and sends
the camera message after which Viser counts a client connected; one test drives Debian's
Chromium (skipped without it, like tests/test_web.py). No test binds a fixed port and every
wait is on a condition with a deadline.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import socket
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from helpers_browser import (
    VIEWPORT,
    OfflineGuard,
    chromium_browser,
    laid_out_charts,
    region,
    screenshot,
    wait_for,
    wait_rendered,
)
from ropearm.web.plan_files import PlanReplays, is_plan_path, load_plan
from ropearm.web.plan_run import PlanRun, attitude_change, attitude_rotvec, predicted_attitude
from ropearm.web.sources import PlanSource, ResultFilesSource
from scipy.spatial.transform import Rotation

import ropearm
from ropearm import jobs
from ropearm.plan.files import save_outcome

SPEC = dict(jobs.QUICK_PLAN)
FILES = ("plan.json", "replay_plan.npz", "replay_naive.npz")
SCENE = (0.0, 0.15, 0.68, 0.95)  # fractions of the browser's viewport: left of the GUI


def magenta(img: np.ndarray) -> np.ndarray:
    """Pixels of the naive arm's translucent magenta (NAIVE_RGB over a light background):
    none of the group colours, the tension colours, the red tip or the grey platform."""
    c = img.astype(int)
    r, g, b = c[..., 0], c[..., 1], c[..., 2]
    return (r > 170) & (r - g > 40) & (b - g > 25)


# ---------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory) -> Path:
    out = jobs.run(jobs.parse("plan", SPEC))
    directory = tmp_path_factory.mktemp("plan") / "plan_dir"
    save_outcome(out.value, directory)
    return directory


@pytest.fixture(scope="module")
def replays(plan_dir) -> PlanReplays:
    return load_plan(plan_dir)


@pytest.fixture(scope="module")
def plan_run(replays) -> PlanRun:
    return PlanRun.from_replays(replays, "plan_dir")


def copy_plan(plan_dir: Path, to: Path, files: tuple[str, ...] = FILES) -> Path:
    to.mkdir(parents=True, exist_ok=True)
    for name in files:
        shutil.copy(plan_dir / name, to / name)
    return to


def rotation_angles(result: ropearm.SimulationResult) -> tuple[np.ndarray, np.ndarray]:
    """(angle (n,), rotation vector (n, 3)) of the platform's rotation from its first
    sample, with scipy's rotations: the angle as 2 atan2(|v|, |w|) of the relative
    quaternion, the vector as scipy's rotation vector (in the initial platform frame)."""
    q = result.state("quaternion")  # w, x, y, z
    rot = Rotation.from_quat(q[:, [1, 2, 3, 0]])  # scipy: x, y, z, w
    rel = rot[0].inv() * rot
    xyzw = rel.as_quat()
    angle = 2.0 * np.arctan2(np.linalg.norm(xyzw[:, :3], axis=1), np.abs(xyzw[:, 3]))
    return angle, rel.as_rotvec()


# ---------------------------------------------------------------------- a minimal client
@contextlib.contextmanager
def viewer_client(port: int) -> Iterator[None]:
    """A Viser client over the viewer's WebSocket: it sends the first camera message (Viser
    then counts the client connected and the viewer makes its session) and reads, in a
    thread, whatever the server sends, until the block ends."""
    import msgspec
    import viser
    from viser import _messages
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    camera = _messages.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0),
        position=(3.0, -3.0, 2.0),
        fov=1.3,
        near=0.01,
        far=100.0,
        image_height=600,
        image_width=800,
        look_at=(0.0, 0.0, 0.7),
        up_direction=(0.0, 0.0, 1.0),
    )
    with connect(
        f"ws://127.0.0.1:{port}/",
        subprotocols=[f"viser-v{viser.__version__}"],
        open_timeout=10,
        origin=None,
        max_size=None,
    ) as ws:
        ws.send(msgspec.msgpack.encode(camera.as_serializable_dict()))
        stop = threading.Event()

        def drain() -> None:
            while not stop.is_set():
                try:
                    ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                except ConnectionClosed:
                    return

        reader = threading.Thread(target=drain, daemon=True)
        reader.start()
        try:
            yield
        finally:
            stop.set()
            reader.join(5)


def only_session(viewer, what: str = "a session showing a run"):
    """The viewer's one session, once it shows a run."""

    def ready():
        sessions = list(viewer.sessions.values())
        return sessions[0] if len(sessions) == 1 and sessions[0].run is not None else None

    return wait_for(ready, 30, what)


# ---------------------------------------------------------------------- reading a plan
def test_plan_source_loads_both_replays(plan_dir, tmp_path):
    from ropearm.web.app import as_source

    assert is_plan_path(plan_dir) and is_plan_path(plan_dir / "plan.json")
    assert not is_plan_path(plan_dir / "replay_plan.npz")
    src = PlanSource(plan_dir)
    (job,) = src.list_jobs()
    assert job["id"] == "plan_dir" and job["status"] == "succeeded" and job["kind"] == "plan"
    got = src.load(job["id"])
    assert isinstance(got, PlanReplays) and got.path == plan_dir.resolve()
    for kind in ("plan", "naive"):
        saved = ropearm.SimulationResult.load(plan_dir / f"replay_{kind}.npz")
        res = getattr(got, kind)
        np.testing.assert_array_equal(res.times, saved.times)
        np.testing.assert_array_equal(res.states, saved.states)
        np.testing.assert_array_equal(res.outputs, saved.outputs)
    assert not np.array_equal(got.plan.states, got.naive.states)  # two different replays
    np.testing.assert_array_equal(got.plan.times, got.naive.times)  # on one time grid
    assert got.document == json.loads((plan_dir / "plan.json").read_text())
    assert got.figures["plan"]["tip_error_m"] == got.document["replay"]["plan"]["tip_error_m"]
    assert src.load(job["id"]) is got  # cached while the files are unchanged
    assert src.load("another job") is None
    # the document itself names the plan too; so does a copy of it elsewhere
    by_doc = PlanSource(plan_dir / "plan.json").load("plan_dir")
    np.testing.assert_array_equal(by_doc.naive.states, got.naive.states)
    copy = copy_plan(plan_dir, tmp_path / "copy")
    fresh = PlanSource(copy)
    first = fresh.load("copy")
    shutil.copy(plan_dir / "replay_plan.npz", copy / "replay_naive.npz")  # rewritten
    assert fresh.load("copy") is not first  # (another size: whatever the clock's grain)
    np.testing.assert_array_equal(fresh.load("copy").naive.states, got.plan.states)
    assert isinstance(as_source(plan_dir), PlanSource)
    assert isinstance(as_source(str(plan_dir / "plan.json")), PlanSource)


def test_attitude_series_of_both_replays(replays, plan_run):
    """The Plan tab's attitude series (mrad in the chart) are the rotation angle of each
    replay's platform quaternion from its start, at the frame shown with every plan
    frame; the last value is the replay figure of plan.json."""
    doc = replays.document
    assert plan_run.n_frames == replays.plan.times.size  # 2838 samples: no stride
    for kind in ("plan", "naive"):
        result = getattr(replays, kind)
        angle, rotvec = rotation_angles(result)
        samples = np.searchsorted(result.times, plan_run.times)  # the same simulated times
        np.testing.assert_array_equal(result.times[samples], plan_run.times)
        np.testing.assert_allclose(plan_run.attitude_rad[kind], angle[samples], rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            plan_run.attitude_rotvec[kind], rotvec[samples], rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(attitude_change(result), angle, rtol=0, atol=1e-12)
        end = doc["replay"][kind]["platform_attitude_change_rad"]
        assert plan_run.attitude_rad[kind][-1] == pytest.approx(end, rel=1e-9)
        tension = result.output("tension")[samples]
        np.testing.assert_allclose(plan_run.tension_span[kind][:, 0], tension.min(axis=1))
        np.testing.assert_allclose(plan_run.tension_span[kind][:, 1], tension.max(axis=1))
    a, b = plan_run.attitude_rad["plan"], plan_run.attitude_rad["naive"]
    assert a[0] == b[0] == 0.0 and a.max() > 1e-4  # a fraction of a milliradian
    assert np.max(np.abs(a - b)) > 1e-5  # the two manoeuvres turn the platform differently
    # the planner's prediction: the norm of its rotation vectors at its nodes, linear
    # between them, held after the last (the replay's settling time)
    pred = doc["predicted"]
    nodes = np.asarray(pred["times_s"])
    expected = np.linalg.norm(np.asarray(pred["platform_attitude_rad"]), axis=1)
    np.testing.assert_allclose(predicted_attitude(doc, nodes), expected, rtol=1e-12)
    np.testing.assert_array_equal(
        plan_run.predicted_attitude_rad, predicted_attitude(doc, plan_run.times)
    )
    after = plan_run.times > nodes[-1]
    assert after.any() and np.all(plan_run.predicted_attitude_rad[after] == expected[-1])


def test_attitude_is_the_rotation_from_the_start_whatever_the_sign():
    """A platform that starts turned and then turns about its own z by known angles, with
    quaternions of either sign and not normalised: the change is those angles."""
    start = Rotation.from_rotvec([0.3, -0.2, 0.1])
    theta = np.array([0.0, 0.01, -0.4, 1.0, 2.5, 3.1])
    turned = start * Rotation.from_rotvec(np.outer(theta, [0.0, 0.0, 1.0]))
    xyzw = turned.as_quat()
    wxyz = xyzw[:, [3, 0, 1, 2]] * np.array([1.0, -1.0, 2.0, -0.5, 1.0, -3.0])[:, None]
    rv = attitude_rotvec(wxyz)
    np.testing.assert_allclose(np.linalg.norm(rv, axis=1), np.abs(theta), atol=1e-12)
    np.testing.assert_allclose(rv, np.outer(theta, [0.0, 0.0, 1.0]), atol=1e-12)


# ---------------------------------------------------------------------- two arms
def test_the_scene_has_two_arms_on_one_timeline(replays):
    """A session of a plan shows the plan's arm and the naive one, each at its frame of the
    playback time, and the Plan tab; a run that is not a plan, opened next, has one arm
    and no Plan tab."""
    from ropearm.web import start_viewer
    from ropearm.web.app import MemorySource
    from ropearm.web.plan_scene import LAYOUTS, NAIVE_RGB

    source = MemorySource({"plan": replays, "a run": replays.plan})
    with start_viewer(source, port=0) as handle, viewer_client(handle.port):
        s = only_session(handle.viewer)
        with s.lock:
            assert s.job_id == "plan" and s.plan is not None
            plan = s.plan
            assert s.run is plan.plan and s.naive is plan.naive
            assert s.scene.links.name == "/arm/links"
            assert s.naive_scene.arm.links.name == "/naive/links"
            assert s.naive_scene.arm.tint == NAIVE_RGB and s.naive_scene.layout == LAYOUTS[0]
            np.testing.assert_array_equal(plan.naive.times, replays.naive.times)
            k = plan.n_frames // 2  # mid-manoeuvre: the two arms are apart
            s.clock.seek_time(float(plan.times[k]))
            s.show(s.clock.frame, force_plots=True)
            assert s.clock.frame == k
            kn = int(plan.naive_frame[k])
            assert plan.naive.times[kn] == plan.times[k]  # the same simulated time
            np.testing.assert_array_equal(
                s.scene.links.batched_positions, plan.plan.body_pos[k, 1:]
            )
            np.testing.assert_array_equal(
                s.naive_scene.arm.links.batched_positions, plan.naive.body_pos[kn, 1:]
            )
            np.testing.assert_array_equal(
                s.naive_scene.arm.balls.batched_positions, plan.naive.ball_pos[kn]
            )
            tips = plan.plan.ball_pos[k, -1], plan.naive.ball_pos[kn, -1]
            assert np.linalg.norm(tips[0] - tips[1]) > 1e-3  # m: two poses, not one twice
            # the Plan tab: its figures, its two charts
            assert s.plan_tab.tab is not None
            figures = replays.document["replay"]
            for kind in ("plan", "naive"):
                value = f"{1e3 * figures[kind]['tip_error_m']:.4g}"
                assert value in s.plan_tab.table.content
            assert [p.handle.title for p in s.plan_tab.plots] == [
                "Platform attitude change",
                "Rope tension, smallest and largest division",
            ]
            x, plan_mrad, naive_mrad = s.plan_tab.plots[0].handle.data[:3]
            at = np.searchsorted(plan.times, x[0])
            assert plan_mrad[0] == pytest.approx(1e3 * plan.attitude_rad["plan"][at])
            assert naive_mrad[0] == pytest.approx(1e3 * plan.attitude_rad["naive"][at])
        # the layouts of the naive arm
        s.set_naive_layout("ghost")
        np.testing.assert_array_equal(s.naive_scene.node.position, (0.0, 0.0, 0.0))
        assert s.naive_scene.node.visible and not s.naive_scene.arm.platform.visible
        single = np.array(s.client.camera.look_at)
        s.set_naive_layout("side by side")
        offset = s.naive_scene.offset
        assert offset[0] > 0 and np.allclose(s.naive_scene.node.position, offset)
        assert all(label.visible for label in s.naive_scene.labels)
        both = np.array(s.client.camera.look_at)  # the camera looks between the two arms
        assert both[0] == pytest.approx(single[0] + 0.5 * offset[0], abs=0.02 * offset[0])
        assert s.plan_tab.layout.value == "side by side"  # the dropdown follows
        s.set_naive_layout("hidden")
        assert not s.naive_scene.node.visible
        with pytest.raises(ValueError, match="layout"):
            s.set_naive_layout("upside down")
        # a run that is not a plan: one arm, no Plan tab
        s.open_job("a run")
        with s.lock:
            assert s.plan is None and s.naive_scene is None and s.naive is None
            assert s.plan_tab.tab is None and s.scene is not None
        s.open_job("plan")
        with s.lock:
            assert s.plan is not None and s.naive_scene.layout == "hidden"  # kept
            assert s.plan_tab.layout.value == "hidden"


# ---------------------------------------------------------------------- the service's jobs
def service_plan_dir(data_dir: Path, job_id: str) -> Path:
    """Where the service keeps a plan job's files (``service.runner.plan_dir`` when it
    exists, else the same layout: ``<data_dir>/plans/<job id>``)."""
    try:
        from ropearm.service.runner import plan_dir
    except ImportError:
        return Path(data_dir) / "plans" / job_id
    return plan_dir(data_dir, job_id)


def test_plan_jobs_of_a_job_list_open_as_two_arms(plan_dir, tmp_path):
    """A job list like the service's: a simulation job's result file and a plan job's
    directory; the plan job loads once its three files are there and opens as two arms."""
    from ropearm.web import start_viewer

    data = tmp_path / "data"
    (data / "results").mkdir(parents=True)
    shutil.copy(plan_dir / "replay_plan.npz", data / "results" / "sim-1.npz")
    jobs_now = [
        {"id": "plan-1", "status": "running", "progress": 0.5, "label": "small, plan of 1 s"},
        {"id": "sim-1", "status": "succeeded", "progress": 1.0, "label": "small, elastic"},
    ]
    src = ResultFilesSource(
        lambda: jobs_now,
        lambda job_id: [data / "results" / f"{job_id}.npz"],
        plan_dir=lambda job_id: service_plan_dir(data, job_id),
    )
    assert [j["id"] for j in src.list_jobs()] == ["plan-1", "sim-1"]
    assert isinstance(src.load("sim-1"), ropearm.SimulationResult)
    assert src.load("plan-1") is None  # no directory yet
    target = service_plan_dir(data, "plan-1")
    copy_plan(plan_dir, target, ("plan.json",))
    assert src.load("plan-1") is None  # the document is written first, the replays next
    copy_plan(plan_dir, target, FILES)
    got = src.load("plan-1")
    assert isinstance(got, PlanReplays) and got.path == target
    assert src.load("plan-1") is got
    jobs_now[0]["status"] = "succeeded"
    with start_viewer(src, port=0) as handle, viewer_client(handle.port):
        viewer = handle.viewer
        assert viewer.multi_job
        # the session shows the run first and then writes the job status: wait for both
        s = wait_for(
            lambda: next(
                (
                    x
                    for x in viewer.sessions.values()
                    if "plan and naive replays" in x.job_status_md.content
                ),
                None,
            ),
            30,
            "a session showing the first job and its status",
        )
        assert s.job_id == "plan-1" and s.plan is not None and s.naive_scene is not None
        s.open_job("sim-1")
        assert s.plan is None and s.naive_scene is None and s.run is not None
        labels = s.job_dropdown.options
        assert any("plan-1" in label and "small, plan of 1 s" in label for label in labels)


# ---------------------------------------------------------------------- bad plans
def test_a_bad_plan_is_named_with_its_path(plan_dir, tmp_path, capsys):
    from ropearm.web import main, start_viewer

    missing = copy_plan(plan_dir, tmp_path / "missing", ("plan.json", "replay_plan.npz"))
    empty = tmp_path / "empty"
    empty.mkdir()
    other = tmp_path / "other"
    other.mkdir()
    (other / "plan.json").write_text(json.dumps({"kind": "ropearm-sweep", "inputs": {}}))
    broken = copy_plan(plan_dir, tmp_path / "broken")
    (broken / "plan.json").write_text("{ not json")
    text = copy_plan(plan_dir, tmp_path / "text")
    (text / "replay_naive.npz").write_text("not a result")
    cases = [
        (missing, str(missing), "replay_naive.npz"),
        (empty, str(empty), "not a plan directory"),
        (other / "plan.json", str(other / "plan.json"), "not a ropearm plan"),
        (broken, str(broken / "plan.json"), "not a JSON plan document"),
        (text, str(text / "replay_naive.npz"), "not a ropearm result"),
        (tmp_path / "nowhere.json", str(tmp_path / "nowhere.json"), "no such file"),
    ]
    for path, named, reason in cases:
        with pytest.raises(ValueError) as err:
            load_plan(path)
        assert str(err.value).startswith("PLAN: ") and named in str(err.value), err.value
        assert reason in str(err.value), err.value
        with pytest.raises(ValueError, match=reason):
            PlanSource(path)
        with pytest.raises(ValueError, match=reason):
            start_viewer(path, port=0)
        code = main([str(path), "--port", "0"])
        err_text = capsys.readouterr().err
        assert code == 2 and "PLAN: " in err_text and named in err_text, err_text
    # a plan saved without replays says so
    bare = tmp_path / "bare"
    bare.mkdir()
    doc = json.loads((plan_dir / "plan.json").read_text())
    doc.pop("replay")
    (bare / "plan.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="saved without its replays"):
        load_plan(bare)


# ---------------------------------------------------------------------- command line
@contextlib.contextmanager
def busy_port() -> Iterator[int]:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        yield int(sock.getsockname()[1])


def view(argv, capsys) -> tuple[int, str, str]:
    from ropearm.web import main

    code = main(["--port", "0", *(str(a) for a in argv)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_checks_its_arguments_with_a_plan(plan_dir, tmp_path, capsys):
    code, _, err = view([plan_dir, "--export-png", tmp_path / "x.jpg"], capsys)
    assert code == 2 and "--export-png" in err
    code, _, err = view([plan_dir, "--port", "70000"], capsys)
    assert code == 2 and "--port" in err
    code, _, err = view([plan_dir, "--fps", "0", "--export-gif", tmp_path / "a.gif"], capsys)
    assert code == 2 and "--fps" in err
    with busy_port() as port:
        code, _, err = view([plan_dir, "--port", port], capsys)
        assert code == 2 and "--port" in err and "in use" in err
        # a bad plan is named before the address is tried
        code, _, err = view([tmp_path / "no_plan_here", "--port", port], capsys)
        assert code == 2 and "in use" not in err and "no_plan_here" in err
        png = tmp_path / "before.png"
        code, _, err = view([plan_dir, "--port", port, "--export-png", png, "--serve"], capsys)
        assert code == 2 and "in use" in err and not png.exists()
    assert not list(tmp_path.iterdir())


def test_cli_exports_a_plan_with_both_arms(plan_dir, tmp_path, capsys):
    """A plan's PNG shows the plan's arm (group colours) and, beside it, the naive one in
    translucent magenta; the HTML playback is written too."""
    from PIL import Image

    png, page = tmp_path / "plan.png", tmp_path / "plan.html"
    code, out, err = view(
        [plan_dir / "plan.json", "--export-png", png, "--export-html", page, "--time", 0.5],
        capsys,
    )
    assert code == 0, err
    assert str(png) in out and str(page) in out
    img = np.asarray(Image.open(png).convert("RGB"))
    assert magenta(img).sum() > 30, magenta(img).sum()
    assert "__VISER_EMBED_DATA__" in page.read_text()


# ---------------------------------------------------------------------- in a browser
@pytest.fixture(scope="module")
def browser():
    """Debian's headless Chromium (skips the test without it or without a font)."""
    with chromium_browser() as b:
        yield b


def test_browser_draws_both_arms_and_the_plan_tab(browser, plan_dir):
    from ropearm.web import start_viewer

    guard = OfflineGuard()
    with start_viewer(plan_dir, port=0) as handle:
        ctx = browser.new_context(viewport=VIEWPORT)
        guard.install(ctx)
        page = ctx.new_page()
        guard.watch(page)
        try:
            page.goto(handle.url)
            page.get_by_role("button", name="Play").wait_for(timeout=60_000)
            wait_rendered(page, ["/arm/links", "/naive/links", "/naive/ropes"])

            def magenta_on_screen():  # the arm's links, about 0.25 % of the scene
                return np.mean(magenta(region(screenshot(page), SCENE))) > 5e-4

            wait_for(magenta_on_screen, 30, "the magenta naive arm on screen", poll=0.2)
            page.get_by_role("tab", name="Plan").click()
            page.get_by_text("Platform attitude change", exact=True).wait_for(timeout=15_000)
            page.get_by_text("residual vibration (µJ)").wait_for()
            wait_for(
                lambda: laid_out_charts(page) >= 2,
                15,
                "the two charts of the Plan tab laid out",
            )
        finally:
            ctx.close()
    guard.assert_offline()


def test_service_plan_jobs_are_listed_and_open_as_two_arms(plan_dir, tmp_path):
    """``ropearm serve``'s job source: plan jobs are listed beside simulations (not the other
    kinds), and a plan job opens as its two replays once its files are in the store."""
    from ropearm.service.runner import plan_dir as store_plan_dir
    from ropearm.service.store import JobStore
    from ropearm.service.viewer_source import viewer_source

    store = JobStore(tmp_path / "data")

    def submit(kind: str, fields: dict) -> str:
        job = jobs.parse(kind, fields)
        checked = jobs.check(job)
        return store.create(kind, checked.spec, checked.size, label=jobs.label(job))[0]["id"]

    sim = submit("simulation", {"preset": "small", "t_end": 0.1, "dt": 1e-4})
    submit("modal", {"preset": "small"})
    plan = submit("plan", SPEC)
    src = viewer_source(store)
    assert [e["id"] for e in src.list_jobs()] == [plan, sim]  # newest first, no modal
    assert src.load(plan) is None  # nothing written yet
    copy_plan(plan_dir, store_plan_dir(store.data_dir, plan))
    loaded = src.load(plan)
    assert isinstance(loaded, PlanReplays)
    assert loaded.plan.times.size == loaded.naive.times.size > 1
