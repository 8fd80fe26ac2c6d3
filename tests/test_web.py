"""The browser viewer (issue 7): kinematics, precomputed frames, exports, and a real browser.

The browser tests drive Debian's ``chromium`` (never a downloaded browser) through
Playwright, headless with WebGL in software (SwiftShader). They wait on real conditions
(the time readout changing, the scene tree holding the arm, WebGL frames drawn, coloured
pixels on screen) with deadlines, and check screenshots with numpy. Without Chromium they
are skipped with one line naming the Debian package (failures with
``ROPEARM_REQUIRE_SYSTEM=1``); every other test runs without it.

No test binds a fixed port (servers take port 0 and report theirs), so the suite passes
while ``ropearm serve`` runs on its defaults (127.0.0.1:8000 and :8080), and none touches
the network (no name is looked up).
"""

from __future__ import annotations

import contextlib
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from helpers_browser import (
    VIEWPORT,
    OfflineGuard,
    changed_fraction,
    chromium_browser,
    coloured_fraction,
    laid_out_charts,
    region,
    screenshot,
    set_slider,
    wait_for,
    wait_http,
    wait_rendered,
)
from helpers_kinematics import body_poses as reference_body_poses
from helpers_kinematics import rope_points as reference_rope_points
from helpers_kinematics import tip_position as reference_tip_position
from ropearm.web import kinematics as kin
from ropearm.web.playback import PlaybackClock
from ropearm.web.run import LoadedRun, colormap
from ropearm.web.sources import CallableJobSource, ResultFilesSource

import ropearm

ARM_REGION = (0.25, 0.15, 0.62, 0.95)  # fractions of the viewport: the arm, left of the GUI
ARTIFACTS = (
    Path(os.environ.get("ROPEARM_WEB_ARTIFACTS", ""))
    if os.environ.get("ROPEARM_WEB_ARTIFACTS")
    else None
)


# ---------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def small_result(small_model) -> ropearm.SimulationResult:
    """Numerical Example 1 on the small preset, 1 s, 101 samples."""
    return ropearm.simulate(small_model, t_end=1.0, dt=3e-4, decimation=33)


@pytest.fixture(scope="module")
def run_file(small_result, tmp_path_factory) -> Path:
    return small_result.save(tmp_path_factory.mktemp("web") / "small_run.npz")


@pytest.fixture(scope="module")
def loaded(small_result) -> LoadedRun:
    return LoadedRun.from_result(small_result, "small_run.npz")


@pytest.fixture(scope="module")
def browser():
    """Debian's headless Chromium (skips the test without it or without a font)."""
    with chromium_browser() as b:
        yield b


@pytest.fixture
def artifacts(tmp_path) -> Path:
    d = ARTIFACTS or tmp_path
    d.mkdir(parents=True, exist_ok=True)
    return d


# ---------------------------------------------------------------------- kinematics and runs
def test_forward_kinematics_matches_the_compiled_outputs(small_model, small_result):
    geom = kin.ArmGeometry.from_description(small_model.description)
    q = small_result.states[:, : small_model.topology.nq]
    pos, rot = kin.forward_kinematics(geom, q)
    n = len(small_result.times)
    np.testing.assert_allclose(pos, small_result.output("body_position"), atol=1e-12)
    np.testing.assert_allclose(
        rot, small_result.output("body_rotation").reshape(n, -1, 3, 3), atol=1e-12
    )
    np.testing.assert_allclose(
        kin.tip_positions(geom, pos, rot), small_result.output("tip_position"), atol=1e-12
    )
    pts = kin.rope_points(geom, pos, rot)
    for r in range(geom.n_ropes):
        ref = reference_rope_points(small_model.description, small_result.states[-1], r)
        np.testing.assert_allclose(
            pts[-1, geom.rope_start[r] : geom.rope_start[r + 1]], ref, atol=1e-12
        )
    quat = kin.matrix_to_quat_batch(rot)
    np.testing.assert_allclose(kin.quat_to_matrix_batch(quat), rot, atol=1e-12)
    rng = np.random.default_rng(1)
    rots = kin.quat_to_matrix_batch(rng.normal(size=(500, 4)))
    rv = rng.normal(size=(200, 3))
    np.testing.assert_allclose(
        kin.quat_to_matrix_batch(kin.matrix_to_quat_batch(rots)), rots, atol=1e-12
    )
    r = kin.rotvec_to_matrix_batch(rv)
    np.testing.assert_allclose(
        r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12
    )


def _expected_segments(desc, x) -> np.ndarray:
    """Division end points (S, 2, 3) at state ``x`` from the independent forward kinematics:
    every rope in description order, division j of a rope joining its points j and j + 1."""
    ends = []
    for r in range(len(desc.driving_ropes)):
        pts = reference_rope_points(desc, x, r)
        ends.append(np.stack([pts[:-1], pts[1:]], axis=1))
    return np.concatenate(ends)


def _float32_atol(reference: np.ndarray) -> float:
    """One float32 ulp of the largest coordinate: the rounding of the viewer's float32 arrays
    (at most half an ulp of each value) and far below any geometric error (>= 1e-4 m)."""
    return float(np.finfo(np.float32).eps * np.max(np.abs(reference)))


def test_loaded_run_precomputes_every_frame(loaded, small_result):
    """Every frame's rope divisions end at the contact points given by an independent forward
    kinematics of that sample's state (tests/helpers_kinematics.py), the bodies' poses are the
    state's, and the motor tension is each rope's first division."""
    desc = small_result.model_description()
    geom = loaded.geometry
    f, s = loaded.n_frames, len(geom.segments)
    assert f == len(small_result.times)
    assert loaded.body_wxyz.shape == (f, geom.n_bodies, 4)
    assert loaded.segments.shape == (f, s, 2, 3) and loaded.segments.dtype == np.float32
    assert loaded.segment_rgb.shape == (f, s, 2, 3) and loaded.segment_rgb.dtype == np.uint8
    for i, x in enumerate(small_result.states):
        segs = _expected_segments(desc, x)
        np.testing.assert_allclose(loaded.segments[i], segs, rtol=0, atol=_float32_atol(segs))
        poses = reference_body_poses(desc, x)
        origins = np.array([p for _, p in poses])
        np.testing.assert_allclose(loaded.body_pos[i], origins, rtol=0, atol=_float32_atol(origins))
        rot = kin.quat_to_matrix_batch(loaded.body_wxyz[i].astype(float))
        np.testing.assert_allclose(rot, np.array([r for r, _ in poses]), rtol=0, atol=1e-6)
        tip = reference_tip_position(desc, x)
        np.testing.assert_allclose(loaded.ball_pos[i, -1], tip, rtol=0, atol=_float32_atol(tip))
    tension = small_result.output("tension")
    first = np.cumsum([0] + [len(r.points) - 1 for r in desc.driving_ropes])[:-1]
    np.testing.assert_array_equal(loaded.motor_tension, tension[:, first])
    lo, hi = loaded.tension_range
    assert lo <= tension.min() + 1e-9 and hi >= tension.max() - 1e-9
    np.testing.assert_array_equal(colormap(np.array([0.0]), lo, hi)[0], (170, 170, 170))
    assert set(loaded.conservation) == {"energy", "linear momentum", "angular momentum"}
    assert max(v.max() for v in loaded.conservation.values()) < 1e-6
    assert loaded.frame_at(0.5) == int(np.searchsorted(loaded.times, 0.5, side="right")) - 1
    strided = LoadedRun.from_result(small_result, "x", max_frames=30)
    assert strided.n_frames <= 31 and strided.times[-1] == small_result.times[-1]


def _eigen_residual(stiff: np.ndarray, mass: np.ndarray, f_hz: float, phi: np.ndarray) -> float:
    """|(K - w^2 M) phi| relative to (|K| + w^2 |M|) |phi|: an eigensolver's backward error,
    about n eps = 4e-15 here; the shape of another frequency gives 1e-8 or more."""
    w2 = (2.0 * np.pi * f_hz) ** 2
    scale = (np.linalg.norm(stiff, 2) + w2 * np.linalg.norm(mass, 2)) * np.linalg.norm(phi)
    return float(np.linalg.norm(stiff @ phi - w2 * (mass @ phi)) / scale)


def test_mode_shapes_and_their_frames(loaded):
    """The viewer's modes are the modal analysis's (frequencies, eigenvectors of (K, M)), and
    a mode's animation frames are the independent forward kinematics of the modal analysis's
    rest state displaced by amplitude x sin(phase) x shape."""
    from ropearm.web.modes import compute_modes, mode_frames
    from scipy.spatial.transform import Rotation

    from ropearm.dynamics.topology import group_matrix
    from ropearm.modal import modal_analysis
    from ropearm.sim.state import initial_state

    desc = loaded.description
    model = ropearm.Model(desc)
    modes = compute_modes(desc)
    elastic = [m for m in modes if m.variant == "elastic"]
    rigid = [m for m in modes if m.variant == "rigid-connecting"]
    ref = modal_analysis(model, variant="elastic")
    ref_rigid = modal_analysis(model, variant="rigid-connecting")
    assert len(elastic) == len(ref.frequencies_hz) == 6 + 2 * loaded.geometry.n_links
    assert len(rigid) == len(ref_rigid.reduced.frequencies_hz)
    assert len(rigid) == 6 + 2 * len(loaded.geometry.group_sizes)
    assert sum(m.rigid_body for m in elastic) == 6
    tmat = group_matrix(model.topology)
    for found, res, to_full in ((elastic, ref, None), (rigid, ref_rigid.reduced, tmat)):
        for m, f_hz, rb in zip(found, res.frequencies_hz, res.rigid_body, strict=True):
            assert m.frequency_hz == pytest.approx(f_hz, rel=1e-12, abs=1e-9)
            assert m.rigid_body == bool(rb)
            if m.rigid_body:
                continue
            assert m.frequency_hz > 0 and abs(m.participation.sum() - 1.0) < 1e-12
            if to_full is None:  # an eigenvector of the elastic (K_v, M_v)
                res_k = _eigen_residual(ref.stiffness_matrix, ref.mass_matrix, f_hz, m.shape)
            else:  # constrained: T^T (K_dv - w^2 M_v) T phi_r = 0 with shape = T phi_r
                phi_r = np.linalg.lstsq(to_full, m.shape, rcond=None)[0]
                np.testing.assert_allclose(to_full @ phi_r, m.shape, atol=1e-12)
                res_k = _eigen_residual(
                    to_full.T @ ref_rigid.stiffness_matrix @ to_full,
                    to_full.T @ ref_rigid.mass_matrix @ to_full,
                    f_hz,
                    phi_r,
                )
            assert res_k < 1e-12, (m.label, res_k)
    # rigid-connecting: every joint of a group moves alike
    m = next(m for m in rigid if not m.rigid_body)
    joints = m.shape[6:].reshape(-1, 2)
    for links in np.split(np.arange(len(joints)), np.cumsum(loaded.geometry.group_sizes)[:-1]):
        np.testing.assert_allclose(joints[links], joints[links[0]][None].repeat(len(links), 0))

    # frames: rest state of the modal analysis (+) a sin(2 pi k / K) phi, independent FK
    mode, amplitude, n_frames = elastic[6], np.radians(3.0), 8
    phi = ref.modes[:, 6]
    arm = sum(lk.length_m for lk in desc.links)
    phi = phi / np.max(np.abs(np.concatenate([phi[:3] / arm, phi[3:]])))  # largest rotation 1
    phi = phi * np.sign(phi @ mode.shape)  # an eigenvector's sign is arbitrary
    np.testing.assert_allclose(mode.shape, phi, rtol=0, atol=1e-9)
    frames = mode_frames(loaded.geometry, mode, amplitude, n_frames=n_frames)
    assert frames.body_pos.shape == (n_frames, loaded.geometry.n_bodies, 3)
    top = model.topology
    rest = initial_state(model)
    r0 = Rotation.from_quat(rest[3:7], scalar_first=True)
    moved = 0.0
    for k in range(n_frames):
        d = amplitude * np.sin(2.0 * np.pi * k / n_frames) * phi
        x = rest.copy()
        x[0:3] = rest[0:3] + r0.apply(d[0:3])  # platform-frame translation
        x[3:7] = (r0 * Rotation.from_rotvec(d[3:6])).as_quat(scalar_first=True)
        x[7 : top.nq] = rest[7 : top.nq] + d[6:]
        poses = reference_body_poses(desc, x)
        origins = np.array([p for _, p in poses])
        np.testing.assert_allclose(frames.body_pos[k], origins, rtol=0, atol=_float32_atol(origins))
        rot = kin.quat_to_matrix_batch(frames.body_wxyz[k].astype(float))
        np.testing.assert_allclose(rot, np.array([r for r, _ in poses]), rtol=0, atol=1e-6)
        segs = _expected_segments(desc, x)
        np.testing.assert_allclose(frames.segments[k], segs, rtol=0, atol=_float32_atol(segs))
        tip = reference_tip_position(desc, x)
        np.testing.assert_allclose(frames.ball_pos[k, -1], tip, rtol=0, atol=_float32_atol(tip))
        moved = max(moved, float(np.max(np.abs(tip - reference_tip_position(desc, rest)))))
    assert moved > 1e-3  # 3 degrees of a bending mode move the tip by millimetres at least


def test_playback_clock_loops_steps_and_measures_the_rate():
    c = PlaybackClock(np.linspace(0.0, 1.0, 11))
    c.play()
    assert c.advance(0.25, now=0.0) and c.frame == 2
    c.speed = 2.0
    c.advance(0.25, now=0.25)
    assert c.frame == 7 and abs(c.real_time_rate() - 2.0) < 1e-9
    c.advance(0.25, now=0.5)  # 1.25 s: wraps to 0.25 s
    assert c.playing and c.frame == 2
    c.loop = False
    c.advance(1.0, now=1.5)
    assert not c.playing and c.frame == 10
    c.step(-3)
    assert c.frame == 7 and not c.playing
    c.step(+10)
    assert c.frame == 10
    c.play()
    assert c.frame == 0 and c.playing  # play after the end starts over


def test_result_files_source_reads_finished_and_partial_results(run_file, tmp_path):
    """The source ``ropearm serve`` builds over its job store: a finished job's result file,
    else a running job's partial one (``<id>.partial.npz``), cached while unchanged."""
    import shutil

    results = tmp_path / "results"
    results.mkdir()
    jobs = [
        {"id": "a", "status": "succeeded", "progress": 1.0, "sim_time": 1.0, "t_end": 1.0},
        {"id": "b", "status": "running", "progress": 0.5, "sim_time": 0.5, "t_end": 1.0},
    ]

    def paths(job_id: str) -> list[Path]:
        return [results / f"{job_id}.npz", results / f"{job_id}.partial.npz"]

    src = ResultFilesSource(lambda: jobs, paths)
    assert [j["id"] for j in src.list_jobs()] == ["a", "b"]
    assert src.load("a") is None and src.load("b") is None
    shutil.copy(run_file, results / "a.npz")
    shutil.copy(run_file, results / "b.partial.npz")
    assert src.load("a").times.size == src.load("b").times.size > 0
    assert src.load("a") is src.load("a")  # cached while the file is unchanged
    partial = src.load("b")
    shutil.copy(run_file, results / "b.npz")  # the job finished: its result comes first
    assert src.load("b") is not partial and src.load("b").times.size == partial.times.size


# ---------------------------------------------------------------------- helpers
@contextlib.contextmanager
def _busy_port() -> Iterator[int]:
    """A port of 127.0.0.1 held by a listening socket inside the block."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        yield int(sock.getsockname()[1])


@contextlib.contextmanager
def _no_lookup() -> Iterator[list[str]]:
    """Inside the block, a host-name lookup (``socket.getaddrinfo`` of a non-numeric host)
    fails at once, without a resolver, and is recorded in the list the block gets."""
    calls: list[str] = []
    real = socket.getaddrinfo

    def getaddrinfo(host, *args, **kwargs):
        kwargs["flags"] = kwargs.get("flags", 0) | socket.AI_NUMERICHOST
        try:
            return real(host, *args, **kwargs)
        except socket.gaierror:
            calls.append(str(host))
            raise

    socket.getaddrinfo = getaddrinfo
    try:
        yield calls
    finally:
        socket.getaddrinfo = real


# ---------------------------------------------------------------------- command line
def _view(argv, capsys):
    """``ropearm view --port 0 ARGV...`` (a ``--port`` in ``argv`` wins): exit status, stdout
    and stderr."""
    from ropearm.web import main

    code = main(["--port", "0", *(str(a) for a in argv)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_rejects_bad_arguments_by_name(run_file, tmp_path, capsys):
    code, _, err = _view([tmp_path / "missing.npz"], capsys)
    assert code == 2 and "RESULT" in err and "no such file" in err
    text = tmp_path / "notes.npz"
    text.write_text("not a result")
    code, _, err = _view([text], capsys)
    assert code == 2 and "RESULT" in err and "not a ropearm result" in err
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    code, _, err = _view([other], capsys)
    assert code == 2 and "RESULT" in err and "missing" in err
    code, _, err = _view([run_file, "--export-png", tmp_path / "x.jpg"], capsys)
    assert code == 2 and "--export-png" in err
    code, _, err = _view([run_file, "--export-gif", tmp_path / "nodir" / "x.gif"], capsys)
    assert code == 2 and "--export-gif" in err
    code, _, err = _view([run_file, "--port", "70000"], capsys)
    assert code == 2 and "--port" in err
    code, _, err = _view([run_file, "--size", "big", "--export-png", tmp_path / "a.png"], capsys)
    assert code == 2 and "--size" in err
    code, _, err = _view([run_file, "--time", "nan", "--export-png", tmp_path / "a.png"], capsys)
    assert code == 2 and "--time" in err
    with _no_lookup() as lookups:  # a malformed name is rejected without asking a resolver
        code, _, err = _view([run_file, "--host", "no such host!"], capsys)
        assert code == 2 and "--host" in err and "not a valid host name" in err
        code, _, err = _view([run_file, "--host=-bad-.example"], capsys)
        assert code == 2 and "--host" in err
    assert not lookups
    with _busy_port() as port:
        code, _, err = _view([run_file, "--port", port], capsys)
        assert code == 2 and "--port" in err and "in use" in err
        # the other arguments are checked before the address: their errors win
        code, _, err = _view([tmp_path / "missing.npz", "--port", port], capsys)
        assert code == 2 and "RESULT" in err and "in use" not in err
        bad_png = tmp_path / "x.jpg"
        code, _, err = _view([run_file, "--port", port, "--export-png", bad_png, "--serve"], capsys)
        assert code == 2 and "--export-png" in err and "in use" not in err
        # serving after an export: a busy port is reported before any file is written
        png = tmp_path / "before.png"
        code, _, err = _view([run_file, "--port", port, "--export-png", png, "--serve"], capsys)
        assert code == 2 and "in use" in err and not png.exists()


SCENE_REGION = (0.1, 0.15, 0.75, 0.95)  # of a CLI export: below the title, left of the bar


def test_cli_exports_png_gif_and_html(run_file, small_result, tmp_path, capsys):
    """``--time`` picks the picture of that moment (it differs from another moment's and is the
    GIF's frame of that moment), and ``--fps`` sets the GIF's frame count and frame delay."""
    from PIL import Image

    png, gif, page = tmp_path / "frame.png", tmp_path / "play.gif", tmp_path / "play.html"
    png0 = tmp_path / "start.png"
    t_png, fps = 0.5, 8.0
    code, out, err = _view(
        [
            run_file,
            "--export-png",
            png,
            "--export-gif",
            gif,
            "--export-html",
            page,
            "--time",
            t_png,
            "--size",
            "640x480",
            "--fps",
            fps,
        ],
        capsys,
    )
    assert code == 0, err
    assert str(png) in out and str(gif) in out and str(page) in out
    code, _, err = _view(
        [run_file, "--export-png", png0, "--time", 0.0, "--size", "640x480"], capsys
    )
    assert code == 0, err
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape == (480, 640, 3)
    scene = region(img, (0.1, 0.1, 0.75, 0.9))  # left of the colour bar
    assert np.mean(scene.min(axis=2) < 230) > 0.05  # platform, axes
    assert coloured_fraction(scene) * scene.shape[0] * scene.shape[1] > 60  # links, ropes, tip
    # two moments, two pictures: the platform turns and the arm swings (6 % of the scene's
    # pixels change between 0 and 0.5 s; the title with the time is outside the region)
    start = np.asarray(Image.open(png0).convert("RGB"))
    assert changed_fraction(region(img, SCENE_REGION), region(start, SCENE_REGION)) > 0.01
    # the GIF plays the 1 s run at 8 frames per second: 1 + 8 frames, 125 ms apart (GIF
    # delays are whole centiseconds: within 10 ms)
    duration = float(small_result.times[-1] - small_result.times[0])
    with Image.open(gif) as g:
        assert g.n_frames == 1 + int(np.floor(duration * fps + 1e-9)) == 9
        frames, delays = [], []
        for k in range(g.n_frames):
            g.seek(k)
            delays.append(g.info["duration"])
            frames.append(np.asarray(g.convert("RGB")))
    assert all(abs(d - 1000.0 / fps) <= 10.0 for d in delays), delays
    assert changed_fraction(frames[0], frames[-1]) > 1e-3
    # the PNG at 0.5 s is the GIF's frame of 0.5 s (k = 0.5 s x fps = 4), not its neighbours
    diff = [changed_fraction(region(f, SCENE_REGION), region(img, SCENE_REGION)) for f in frames]
    k_png = round(t_png * fps)
    assert int(np.argmin(diff)) == k_png, diff
    assert diff[k_png] < 0.2 * min(diff[k_png - 1], diff[k_png + 1]), diff
    text = page.read_text()
    assert "__VISER_EMBED_DATA__" in text and len(text) > 100_000
    assert not re.search(r"<script[^>]+src=[\"']https?://", text)  # no external scripts


# ---------------------------------------------------------------------- in a browser
def _readout_time(page) -> float:
    text = page.get_by_text(re.compile(r"t = [0-9.]+ s")).first.inner_text()
    return float(re.search(r"t = ([0-9.]+) s", text).group(1))


def _open_viewer(browser, url: str, guard: OfflineGuard):
    ctx = browser.new_context(viewport=VIEWPORT)
    guard.install(ctx)
    page = ctx.new_page()
    guard.watch(page)
    page.goto(url)
    page.get_by_role("button", name="Play").wait_for(timeout=60_000)
    wait_rendered(page, ["/arm/links", "/arm/ropes", "/arm/platform"])
    return ctx, page


def _wait_arm_drawn(page, timeout: float = 30.0) -> np.ndarray:
    """A screenshot once the arm's colours are on the canvas (rendered, not just loaded)."""
    return wait_for(
        lambda: (lambda im: im if coloured_fraction(region(im, ARM_REGION)) > 0.004 else None)(
            screenshot(page)
        ),
        timeout,
        "the arm to be drawn",
        poll=0.2,
    )


def test_viewer_plays_switches_views_and_selects_a_mode(browser, run_file, artifacts):
    from ropearm.web import start_viewer

    guard = OfflineGuard()
    with start_viewer(run_file, port=0) as viewer:
        assert viewer.host == "127.0.0.1"
        ctx, page = _open_viewer(browser, viewer.url, guard)
        try:
            first = _wait_arm_drawn(page)
            screenshot(page, artifacts / "viewer_t0.png")
            assert _readout_time(page) == 0.0
            page.get_by_role("button", name="Play").click()
            t1 = wait_for(
                lambda: (lambda t: t if t > 0.0 else None)(_readout_time(page)),
                15,
                "the time readout to advance",
            )
            wait_for(lambda: _readout_time(page) > t1 + 0.2, 15, "the time to keep advancing")
            wait_for(
                lambda: page.get_by_text(re.compile(r"real-time rate [0-9.]+x")).count(),
                10,
                "a real-time rate readout",
            )
            page.get_by_role("button", name="Pause").click()
            later = wait_for(
                lambda: (
                    lambda im: (
                        im
                        if changed_fraction(region(im, ARM_REGION), region(first, ARM_REGION))
                        > 2e-3
                        else None
                    )
                )(screenshot(page)),
                15,
                "the picture to change with the playback time",
            )
            screenshot(page, artifacts / "viewer_playing.png")
            assert coloured_fraction(region(later, ARM_REGION)) > 0.004
            t_paused = _readout_time(page)
            page.get_by_role("button", name="+1 frame").click()
            wait_for(lambda: _readout_time(page) > t_paused, 10, "a step forwards")

            page.get_by_role("tab", name="Plots").click()
            page.get_by_text("Rope tension at the motor").wait_for(timeout=15_000)
            page.get_by_text("Tension along the rope (capstan profile)").wait_for()
            wait_for(
                lambda: laid_out_charts(page) >= 4,
                15,
                "four charts laid out",
            )
            screenshot(page, artifacts / "viewer_plots.png")

            page.get_by_role("tab", name="Modes").click()
            page.get_by_text(re.compile(r"\d+ elastic and \d+ rigid-connecting modes")).wait_for(
                timeout=60_000
            )
            page.get_by_label("Mode", exact=True).click()
            page.get_by_role("option", name=re.compile(r"^elastic #7: ")).click()
            page.get_by_text(re.compile(r"elastic mode 7")).wait_for(timeout=15_000)
            assert page.get_by_text(re.compile(r"group 0")).count() >= 1
            shot_a = _wait_arm_drawn(page)
            wait_for(
                lambda: (
                    changed_fraction(
                        region(screenshot(page), ARM_REGION), region(shot_a, ARM_REGION)
                    )
                    > 5e-4
                ),
                15,
                "the mode to animate",
            )
            screenshot(page, artifacts / "viewer_mode.png")
        finally:
            ctx.close()
    guard.assert_offline()


def test_gui_exports_download_html_png_and_gif(browser, run_file, tmp_path):
    from PIL import Image
    from ropearm.web import start_viewer

    guard = OfflineGuard()
    with start_viewer(run_file, port=0) as viewer:
        ctx, page = _open_viewer(browser, viewer.url, guard)
        try:
            _wait_arm_drawn(page)
            page.get_by_role("tab", name="Export").click()
            set_slider(page, "GIF frames", 5)  # a browser render takes ~0.7 s in software
            wait_for(
                lambda: (
                    viewer.viewer.sessions
                    and all(
                        s.export_tab.gif_frames.value == 5 for s in viewer.viewer.sessions.values()
                    )
                ),
                10,
                "the GIF frames slider",
            )
            files = {}
            for button in (
                "Download PNG of this view",
                "Download HTML playback",
                "Download GIF of the playback",
            ):
                with page.expect_download(timeout=90_000) as info:
                    page.get_by_role("button", name=button).click()
                d = info.value
                files[Path(d.suggested_filename).suffix] = path = tmp_path / d.suggested_filename
                d.save_as(path)
        finally:
            ctx.close()
    guard.assert_offline()
    img = np.asarray(Image.open(files[".png"]).convert("RGB"))
    assert img.shape[0] >= 64 and coloured_fraction(img) > 0.002  # rendered by the browser
    assert "__VISER_EMBED_DATA__" in files[".html"].read_text()
    with Image.open(files[".gif"]) as g:
        assert g.n_frames == 5


def test_two_tabs_play_independently(browser, run_file):
    from ropearm.web import start_viewer

    guard = OfflineGuard()
    with start_viewer(run_file, port=0) as viewer:
        ctx_a, a = _open_viewer(browser, viewer.url, guard)
        ctx_b, b = _open_viewer(browser, viewer.url, guard)
        try:
            wait_for(lambda: len(viewer.viewer.sessions) == 2, 15, "two sessions")
            a.get_by_role("button", name="Play").click()
            wait_for(lambda: _readout_time(a) > 0.1, 15, "tab A to play")
            assert _readout_time(b) == 0.0  # B has its own timeline
            b.get_by_role("button", name="Play").click()
            ta = _readout_time(a)
            wait_for(lambda: _readout_time(b) > 0.1, 15, "tab B to play")
            wait_for(lambda: _readout_time(a) != ta, 15, "tab A to keep playing")
        finally:
            ctx_a.close()
            ctx_b.close()
    guard.assert_offline()


def test_job_list_shows_a_running_job_as_it_grows(browser, small_result):
    """`ropearm serve` mode: a job source whose running job's partial result grows."""
    from ropearm.web import start_viewer

    n = len(small_result.times)
    state = {"samples": n // 2, "status": "running"}

    def part() -> ropearm.SimulationResult:
        k = state["samples"]
        return ropearm.SimulationResult(
            small_result.times[:k],
            small_result.states[:k],
            small_result.outputs[:k],
            small_result.metadata,
        )

    cache = {}

    def load(job_id):
        key = state["samples"]
        if key not in cache:
            cache[key] = part()
        return cache[key]

    def jobs():
        return [
            {
                "id": "job-1234567890",
                "status": state["status"],
                "progress": state["samples"] / n,
                "label": "small",
            }
        ]

    guard = OfflineGuard()
    with start_viewer(CallableJobSource(jobs, load), port=0) as viewer:
        ctx, page = _open_viewer(browser, viewer.url, guard)
        try:
            page.get_by_text(re.compile(r"running, \d+ frames")).wait_for(timeout=15_000)
            assert page.get_by_text(f"{n // 2} frames").count() >= 1
            state["samples"], state["status"] = n, "succeeded"
            page.get_by_text(re.compile(rf"succeeded, {n} frames")).wait_for(timeout=20_000)
        finally:
            ctx.close()
    guard.assert_offline()


def test_html_export_plays_offline(browser, loaded, tmp_path, artifacts):
    from ropearm.web.export import export_html

    path = tmp_path / "playback.html"
    export_html(loaded, path)
    guard = OfflineGuard()
    ctx = browser.new_context(viewport=VIEWPORT)
    guard.install(ctx)
    page = ctx.new_page()
    guard.watch(page)
    try:
        page.goto(path.resolve().as_uri())
        wait_rendered(page, ["/arm/links", "/arm/ropes"])
        first = _wait_arm_drawn(page)
        screenshot(page, artifacts / "export_a.png")
        times = page.locator("input")

        def playback_time() -> float | None:
            for v in times.evaluate_all("els => els.map(e => e.value)"):
                if re.fullmatch(r"\d+\.\d", v):
                    return float(v)
            return None

        t0 = wait_for(playback_time, 15, "the playback time readout")
        wait_for(lambda: playback_time() not in (None, t0), 15, "the playback to advance")
        wait_for(
            lambda: (
                changed_fraction(region(screenshot(page), ARM_REGION), region(first, ARM_REGION))
                > 2e-3
            ),
            15,
            "the picture to change during the playback",
        )
        screenshot(page, artifacts / "export_b.png")
        assert not [w for w in guard.seen if w.startswith("ws")]  # no server behind it
    finally:
        ctx.close()
    guard.assert_offline()


# ---------------------------------------------------------------------- signals
def _served_url(lines: queue.Queue, timeout: float) -> str:
    """The URL from ``ropearm view``'s line ``... at http://HOST:PORT/ (Ctrl+C to stop)``."""
    seen = []

    def url() -> str | None:
        while True:
            try:
                line = lines.get_nowait()
            except queue.Empty:
                return None
            seen.append(line)
            m = re.search(r" at (http://\S+/) \(Ctrl\+C", line)
            if m:
                return m.group(1)

    try:
        return wait_for(url, timeout, "the served URL", poll=0.1)
    except AssertionError as exc:
        raise AssertionError(f"{exc}; stdout so far: {seen}") from None


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_server_stops_cleanly_on_signals(run_file, sig):
    proc = subprocess.Popen(
        [sys.executable, "-m", "ropearm.web", str(run_file), "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines: queue.Queue[str] = queue.Queue()
    out_lines: list[str] = []
    err_lines: list[str] = []

    def read(stream, into: list[str], also: queue.Queue | None) -> None:
        for line in stream:
            into.append(line)
            if also is not None:
                also.put(line)

    readers = [
        threading.Thread(target=read, args=(proc.stdout, out_lines, lines), daemon=True),
        threading.Thread(target=read, args=(proc.stderr, err_lines, None), daemon=True),
    ]
    for r in readers:
        r.start()
    try:
        url = _served_url(lines, timeout=60)
        assert url.startswith("http://127.0.0.1:") and not url.endswith(":0/"), url
        wait_http(url, timeout=60)
        proc.send_signal(sig)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    for r in readers:
        r.join(10)
    out, err = "".join(out_lines), "".join(err_lines)
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "Traceback" not in out, err
    assert "stopped" in out


def test_start_viewer_rejects_a_bad_source():
    from ropearm.web import start_viewer

    with pytest.raises(TypeError, match="source"):
        start_viewer(42, port=0)
    with pytest.raises(ValueError, match="no such file"):
        start_viewer("/nonexistent/run.npz", port=0)


def test_arguments_are_checked_before_anything_binds(run_file, loaded, tmp_path, monkeypatch):
    """A bad argument is named even when the port is taken (the address is tried last), and
    no server is started for it; a malformed host is never looked up."""
    import viser
    from ropearm.web import start_viewer
    from ropearm.web.app import Viewer, check_bindable
    from ropearm.web.export import export_gif, export_html, export_png

    def no_server(*args, **kwargs):
        raise AssertionError("a server was started before the arguments were checked")

    monkeypatch.setattr(viser, "ViserServer", no_server)
    with _busy_port() as port:
        with pytest.raises(TypeError, match="source"):
            start_viewer(42, port=port)
        with pytest.raises(ValueError, match="no such file"):
            start_viewer("/nonexistent/run.npz", port=port)
        with pytest.raises(TypeError, match="source"):
            Viewer(42, port=port)
        with pytest.raises(TypeError, match="label"):
            start_viewer(run_file, port=port, label=3)
        with pytest.raises(ValueError, match=r"^port: .*in use"):
            start_viewer(run_file, port=port)
    for bad, name in (
        ({"port": -1}, "port"),
        ({"port": 70000}, "port"),
        ({"port": "8080"}, "port"),
        ({"host": ""}, "host"),
        ({"host": "no such host!"}, "host"),
    ):
        with _no_lookup() as lookups, pytest.raises(ValueError, match=rf"^{name}: "):
            start_viewer(run_file, **bad)
        assert not lookups
    with pytest.raises(ValueError, match=r"^--host: "):
        check_bindable("a..b", 0, ("--host", "--port"))
    with pytest.raises(ValueError, match=r"^path: "):
        export_html(loaded, tmp_path / "missing" / "a.html")
    with pytest.raises(ValueError, match=r"^speed: "):
        export_html(loaded, speed=0.0)
    with pytest.raises(ValueError, match=r"^fps: "):
        export_gif(loaded, tmp_path / "a.gif", fps=float("nan"))
    with pytest.raises(ValueError, match=r"^size: "):
        export_png(loaded, tmp_path / "a.png", size=(10, 10))
    with pytest.raises(ValueError, match=r"^t: "):
        export_png(loaded, tmp_path / "a.png", t=float("inf"))
    assert not list(tmp_path.iterdir())


def test_obstacles_forces_and_clearance_follow_the_run(small_obstacles_model):
    """A run into a wall: the loaded run carries the contact outputs; the scene draws every
    obstacle, one force arrow per pair from its contact point along its force (the largest
    ARROW_M long) and the links' sleeves red where they touch; the plots add the clearance."""
    import viser
    from ropearm.web.obstacles import ARROW_M, ObstacleScene, clearance_rgb
    from ropearm.web.plots import RunPlots

    desc = small_obstacles_model.description.replace_values(
        {"environment.obstacles[0].position_m": [0, 0, 0.9805]}  # 0.5 mm beyond the tip
    )
    model = small_obstacles_model.with_description(desc)
    res = ropearm.simulate(model, t_end=0.05, dt=2e-4, inputs={"tip_force": [0, 0, 5.0]})
    run = LoadedRun.from_result(res)
    contact = run.contact
    assert contact is not None and contact.points.shape == (run.n_frames, 14, 3)
    last = run.n_frames - 1
    assert contact.min_clearance[last] < 0 < contact.max_force[last]
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        layer = ObstacleScene(server.scene, run, "/environment")
        assert len(layer.handles) == 1 + len(desc.obstacles) + 2  # frame, meshes, sleeves, arrows
        layer.show_frame(last)
        shafts = np.asarray(layer.arrows.points)
        np.testing.assert_allclose(shafts[:, 0], contact.points[last], atol=1e-6)
        lengths = np.linalg.norm(shafts[:, 1] - shafts[:, 0], axis=1)
        largest = np.max(np.linalg.norm(contact.forces, axis=2))
        force = np.linalg.norm(contact.forces[last], axis=1)
        np.testing.assert_allclose(lengths, ARROW_M * force / largest, rtol=1e-5, atol=1e-9)
        colours = np.asarray(layer.sleeves.batched_colors)
        np.testing.assert_array_equal(colours, clearance_rgb(contact.body_clearance[last, :-1]))
        assert tuple(colours[-1]) == (220, 40, 40)  # the last link touches the wall
        plots = RunPlots(server.gui, run)
        assert plots.contact is not None
        plots.update(last, force=True)
        layer.remove()
    finally:
        server.stop()
