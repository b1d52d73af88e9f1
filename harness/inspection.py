"""``harness inspect``: the states a trained run's rewards rank highest and lowest, as frames (fig:top_bottom_task_mvr).

States come from the run's recordings (``<run>/recordings/*.mcap``, the latest ``episodes`` of them: observations,
task rewards, physics states and the episode's scene), or, when it has none, from ``episodes`` rollouts of its
evaluation protocol.
Each state gets r_task (the reward of the transition taken from it) and the shaped reward r^M the agent learns
from under the checkpoint's method (`runtime.shaping.Shaping.per_transition`). The top-k and bottom-k states by
each (at least ``min_gap`` steps apart within an episode, so one moment does not fill a row) are rendered from
their physics states, each in its own episode's scene, from one view and annotated with both rewards. The
method's reference sequences (`RewardMethod.reference_sequences`, MVR's D_ref) follow as frame strips: the frames
the VLM saw where the episode they came from was recorded, else (they keep observations only) a heat map of the
observation vector over the sequence's steps. Outputs: one PNG and one self-contained HTML page (images embedded
as base64 PNG).
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from core.rendering import SceneRenderer
from harness.trained import TrainedRun, load_trained
from methods.base import ReferenceSequence
from runtime.images import encode_png
from runtime.recording import list_recordings, read_recording, recording_path
from runtime.runs import RunDirError, atomic_write_json, atomic_write_text
from runtime.segments import frame_indices
from runtime.shaping import Shaping

Log = Callable[[str], Any]
STRIP_FRAMES = 8
"""Frames per reference strip (ViCLIP's clip length)."""


# ------------------------------------------------------------------------------------------ ranking


def rank(values: np.ndarray, episodes: np.ndarray, steps: np.ndarray, k: int, top: bool = True,
         min_gap: int = 0) -> list[int]:
    """Indices of the ``k`` highest (``top``) or lowest ``values``, best first, no two of one episode closer than
    ``min_gap`` steps; ties keep the earlier (episode, step). NaN values are never chosen."""
    values, episodes, steps = np.asarray(values, np.float64), np.asarray(episodes), np.asarray(steps)
    ok = np.flatnonzero(np.isfinite(values))
    key = -values[ok] if top else values[ok]
    order = ok[np.lexsort((steps[ok], episodes[ok], key))]
    chosen: list[int] = []
    for i in order:
        if len(chosen) == k:
            break
        if min_gap > 0 and any(episodes[j] == episodes[i] and abs(int(steps[j]) - int(steps[i])) < min_gap
                               for j in chosen):
            continue
        chosen.append(int(i))
    return chosen


@dataclass
class States:
    """Candidate states: one row per state of every episode used."""

    episodes: np.ndarray
    """int64[N] episode index (recordings: the training episode's)."""
    steps: np.ndarray
    """int64[N] step inside its episode."""
    observations: np.ndarray
    r_task: np.ndarray
    shaped: np.ndarray
    physics: np.ndarray | None
    """float64[N, P] or None (then nothing can be rendered)."""
    source: str
    scenes: list[dict[str, np.ndarray] | None]
    """The scene of each episode used, in the order of ``part``."""
    part: np.ndarray
    """int64[N]: which entry of ``scenes`` a state's episode is."""


def collect(trained: TrainedRun, episodes: int, log: Log = print) -> States:
    """The candidate states: the latest ``episodes`` recordings, else ``episodes`` rollouts (see the docstring)."""
    shaping = Shaping(trained.method)
    parts: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]] = []
    scenes: list[dict[str, np.ndarray] | None] = []
    files = list_recordings(trained.path / "recordings")
    if files:
        files = sorted(files, key=lambda p: p.name)[-episodes:]
        log(f"[inspect] reading {len(files)} recordings from {trained.path / 'recordings'}")
        for f in files:
            rec = read_recording(f, decode_images=False)
            if rec.task_rewards is None or not len(rec.obs) or rec.physics_states is None:
                continue
            if rec.scene is None:
                log(f"[notice] {f.name} holds no scene (recorded before episodes carried theirs): its frames are "
                    "drawn in the model's compiled scene and may show other object placements")
            scenes.append(rec.scene)
            obs = rec.obs.astype(np.float32)
            parts.append((_episode_of(f), obs, np.concatenate([obs[1:], obs[-1:]]), rec.task_rewards,
                          np.zeros(len(obs), np.float32), rec.physics_states))
        source = f"{len(parts)} recorded training episodes ({trained.path / 'recordings'})"
        if not parts:
            raise RunDirError(f"{trained.path / 'recordings'} holds no recording with states, task rewards and "
                              "physics states")
    else:
        log(f"[inspect] no recordings: rolling out {episodes} episodes of the evaluation protocol")
        for i, ep in enumerate(trained.rollouts(episodes)):
            nxt = np.concatenate([ep.observations[1:], ep.final_observation[None]])
            parts.append((i, ep.observations, nxt, ep.task_rewards, ep.successes, ep.physics))
            scenes.append(ep.scene)
        source = f"{episodes} rollouts of the evaluation protocol at step {trained.step:,}"
    shaped = [shaping.per_transition(o, n, r, s)[1] for _, o, n, r, s, _ in parts]
    return States(
        episodes=np.concatenate([np.full(len(o), e, np.int64) for e, o, *_ in parts]),
        steps=np.concatenate([np.arange(len(o), dtype=np.int64) for _, o, *_ in parts]),
        observations=np.concatenate([o for _, o, *_ in parts]),
        r_task=np.concatenate([np.asarray(r, np.float64) for _, _, _, r, _, _ in parts]),
        shaped=np.concatenate([np.asarray(s, np.float64) for s in shaped]),
        physics=np.concatenate([p for *_, p in parts]) if all(p is not None for *_, p in parts) else None,
        source=source, scenes=scenes,
        part=np.concatenate([np.full(len(o), j, np.int64) for j, (_, o, *_) in enumerate(parts)]))


def _episode_of(path: Path) -> int:
    """The episode index in ``episode_000042.mcap`` (-1 when the name has none)."""
    digits = "".join(c for c in path.stem.split("_")[-1] if c.isdigit())
    return int(digits) if digits else -1


# ------------------------------------------------------------------------------------------ pictures


@dataclass
class Frame:
    """One ranked state and its picture."""

    image: np.ndarray
    """uint8[H, W, 3]."""
    r_task: float
    shaped: float
    episode: int
    step: int


@dataclass
class Strip:
    """One reference sequence shown as a strip."""

    image: np.ndarray
    """uint8[H, W, 3]: frames side by side, or the observation heat map."""
    score: float
    episode: int
    start: int
    shows: str
    """What the strip is (``frames from the recording`` / ``observations``)."""


def heatmap(states: np.ndarray, lo: np.ndarray, hi: np.ndarray, height: int = 48, width: int = 512) -> np.ndarray:
    """An observation sequence [T, D] as uint8[height, width, 3]: rows dimensions, columns steps, viridis of the
    value scaled to [lo, hi] per dimension."""
    from matplotlib import colormaps

    span = np.where(hi > lo, hi - lo, 1.0)
    x = np.clip((np.asarray(states, np.float64) - lo) / span, 0, 1).T  # [D, T]
    rows = np.linspace(0, x.shape[0] - 1, height).round().astype(int)
    cols = np.linspace(0, x.shape[1] - 1, width).round().astype(int)
    rgba = colormaps["viridis"](x[np.ix_(rows, cols)])
    return (rgba[..., :3] * 255).round().astype(np.uint8)


def reference_strips(trained: TrainedRun, refs: Sequence[ReferenceSequence], renderer: SceneRenderer | None,
                     view: str) -> list[Strip]:
    """One strip per reference sequence (see the module docstring for what each shows)."""
    if not refs:
        return []
    flat = np.concatenate([r.states for r in refs])
    lo, hi = flat.min(0), flat.max(0)
    align = trained.method.filming.frame_align if trained.method.filming is not None else "start"
    strips = []
    for r in refs:
        frames, shows = None, ""
        path = recording_path(trained.path, r.episode_index)
        if r.episode_index >= 0 and path.is_file():
            rec = read_recording(path)
            n = min(STRIP_FRAMES, len(r.states))
            steps = frame_indices(r.start, len(r.states), n, align)  # type: ignore[arg-type]
            v = view if view in rec.frame_steps else (rec.views[0] if rec.views else "")
            have = rec.frame_steps.get(v, np.zeros(0, np.int64))
            inside = [i for i, s in enumerate(have) if r.start <= s < r.start + len(r.states)]
            if inside:
                pick = np.linspace(0, len(inside) - 1, min(len(inside), 2 * STRIP_FRAMES)).round().astype(int)
                frames = rec.frames[v][[inside[i] for i in pick]]
                shows = f"the frames of recording {path.name} ({v}), what the VLM saw"
            elif rec.physics_states is not None and renderer is not None and len(rec.physics_states) > steps[-1]:
                frames = np.stack([_render(renderer, rec.physics_states[s], view, rec.scene) for s in steps])
                shows = f"states of recording {path.name} rendered from {view}"
        if frames is None:
            strips.append(Strip(heatmap(r.states, lo, hi), r.score, r.episode_index, r.start,
                                "observations (the method keeps no physics states and the episode was not recorded): "
                                "rows are observation dimensions, columns steps, colour the value scaled per "
                                "dimension over D_ref"))
        else:
            strips.append(Strip(np.concatenate(list(frames), axis=1), r.score, r.episode_index, r.start, shows))
    return strips


def _render(renderer: SceneRenderer, state: np.ndarray, view: str, scene: dict[str, np.ndarray] | None,
            ) -> np.ndarray:
    """One state of an episode, drawn in that episode's scene."""
    renderer.set_scene(scene)
    renderer.set_state(state)
    return renderer.render(view)


GROUPS = (("r_task", True, "Top-{k} by r_task"), ("r_task", False, "Bottom-{k} by r_task"),
          ("shaped", True, "Top-{k} by {r}"), ("shaped", False, "Bottom-{k} by {r}"))
"""The four rows: (ranking key, top?, title)."""


def ranked_frames(states: States, k: int, min_gap: int, renderer: SceneRenderer, view: str,
                  ) -> list[list[Frame]]:
    """The four rows of `GROUPS`, rendered."""
    rows = []
    for key, top, _ in GROUPS:
        idx = rank(getattr(states, key), states.episodes, states.steps, k, top, min_gap)
        assert states.physics is not None
        rows.append([Frame(_render(renderer, states.physics[i], view, states.scenes[int(states.part[i])]),
                           float(states.r_task[i]),
                           float(states.shaped[i]), int(states.episodes[i]), int(states.steps[i])) for i in idx])
    return rows


def _caption(f: Frame, r: str) -> str:
    return f"r_task {f.r_task:.3g} | {r} {f.shaped:.3g}\nepisode {f.episode}, step {f.step}"


def write_png(rows: Sequence[Sequence[Frame]], titles: Sequence[str], strips: Sequence[Strip], r: str,
              path: Path, title: str = "") -> Path:
    """The ranked rows (k frames each, both rewards above every frame) and the strips below, as one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = max([len(row) for row in rows] + [1])
    width = max(1.7 * k, 8.0)
    strip_h = [width * s.image.shape[0] / s.image.shape[1] + 0.35 for s in strips]
    heights = [width / k + 0.45] * len(rows) + strip_h
    total = sum(heights) + 0.6
    fig = plt.figure(figsize=(width, total))
    grid = fig.add_gridspec(len(heights), k, height_ratios=heights, hspace=0.45, wspace=0.06, left=0.03,
                            right=0.99, bottom=0.1 / total, top=1 - 0.6 / total)
    for r_i, (row, row_title) in enumerate(zip(rows, titles, strict=True)):
        for c in range(k):
            ax = fig.add_subplot(grid[r_i, c])
            ax.axis("off")
            if c < len(row):
                ax.imshow(row[c].image)
                ax.set_title(_caption(row[c], r), fontsize=6)
            if c == 0:
                ax.text(-0.08, 0.5, row_title, transform=ax.transAxes, rotation=90, ha="right", va="center",
                        fontsize=8)
    for s_i, s in enumerate(strips):
        ax = fig.add_subplot(grid[len(rows) + s_i, :])
        ax.axis("off")
        ax.imshow(s.image, aspect="auto")
        ax.set_title(f"D_ref #{s_i + 1}: score {s.score:.3g}, episode {s.episode}, steps {s.start}+ "
                     f"({s.shows.split(':')[0]})", fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9, y=1 - 0.15 / total)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _img(image: np.ndarray, alt: str) -> str:
    data = base64.b64encode(encode_png(image)).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(alt)}">'


def write_html(rows: Sequence[Sequence[Frame]], titles: Sequence[str], strips: Sequence[Strip], r: str,
               path: Path, title: str, notes: Sequence[str]) -> Path:
    """The same content as `write_png` as one self-contained page: every frame and strip an embedded image."""
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">', f"<title>{html.escape(title)}</title>",
             "<style>body{font-family:sans-serif;margin:1em}figure{display:inline-block;margin:4px;text-align:center}"
             "figcaption{font-size:11px;white-space:pre-line}img{max-width:100%}.strip img{width:100%}</style>",
             "</head><body>", f"<h1>{html.escape(title)}</h1>"]
    parts += [f"<p>{html.escape(n)}</p>" for n in notes]
    for row, row_title in zip(rows, titles, strict=True):
        parts.append(f"<h2>{html.escape(row_title)}</h2><div>")
        for f in row:
            cap = _caption(f, r)
            parts.append(f"<figure>{_img(f.image, cap)}<figcaption>{html.escape(cap)}</figcaption></figure>")
        parts.append("</div>")
    parts.append(f"<h2>Reference set D_ref ({len(strips)} sequences, best first)</h2>")
    if not strips:
        parts.append("<p>The method keeps no reference sequences.</p>")
    for i, s in enumerate(strips):
        cap = f"#{i + 1}: score {s.score:.4g}, episode {s.episode}, steps from {s.start}; shows {s.shows}"
        parts.append(f'<figure class="strip">{_img(s.image, cap)}<figcaption>{html.escape(cap)}</figcaption></figure>')
    parts.append("</body></html>")
    atomic_write_text(path, "\n".join(parts) + "\n")
    return path


# ------------------------------------------------------------------------------------------ the command


def inspect_run(path: Path, k: int = 8, episodes: int = 20, out: Path | None = None, checkpoint: str | None = None,
                view: str | None = None, min_gap: int = 10, log: Log = print) -> list[Path]:
    """``harness inspect``: write ``inspect.png``, ``inspect.html`` and ``frames.json`` (default ``<run>/inspect/``)."""
    trained = load_trained(Path(path), checkpoint, record_physics=True, log=log)
    try:
        rig = trained.task.camera_rig
        views = trained.method.camera_views()
        view = view or (views[0] if views else rig.mvr_views()[0])
        rig.get(view)  # an unknown view fails naming the rig's views
        states = collect(trained, episodes, log)
        if states.physics is None:
            raise RunDirError("the episodes carry no physics states: nothing can be rendered")
        r = trained.cfg.render
        renderer = SceneRenderer(trained.model, rig, r.width, r.height, r.visual)
        try:
            rows = ranked_frames(states, k, min_gap, renderer, view)
            refs = trained.method.reference_sequences()
            strips = reference_strips(trained, refs, renderer, view)
        finally:
            renderer.close()
    finally:
        trained.close()
    shaped_name = f"r^{trained.method_title}"
    titles = [t.format(k=k, r=shaped_name) for *_, t in GROUPS]
    title = f"{trained.label}, {trained.checkpoint.name}/ at step {trained.step:,}"
    notes = [f"States: {states.source}; {len(states.r_task):,} in all. Frames rendered from view {view}. "
             f"{shaped_name} is the reward the agent learns from under the checkpoint's method; r_task the task "
             f"reward of the transition taken from the state. Chosen states are at least {min_gap} steps apart "
             "within an episode."]
    shows = sorted({s.shows for s in strips})
    if shows:
        notes.append("D_ref strips show " + "; ".join(shows) + ".")
    out = Path(out) if out is not None else Path(path) / "inspect"
    out.mkdir(parents=True, exist_ok=True)
    written = [write_png(rows, titles, strips, shaped_name, out / "inspect.png", title),
               write_html(rows, titles, strips, shaped_name, out / "inspect.html", title, notes)]
    summary = {"run": trained.label, "checkpoint": trained.checkpoint.name, "step": trained.step, "view": view,
               "source": states.source, "k": k, "min_gap": min_gap,
               "rows": {t: [{"episode": f.episode, "step": f.step, "r_task": f.r_task, "shaped": f.shaped}
                            for f in row] for t, row in zip(titles, rows, strict=True)},
               "reference": [{"score": s.score, "episode": s.episode, "start": s.start, "shows": s.shows}
                             for s in strips]}
    atomic_write_json(out / "frames.json", json.loads(json.dumps(summary)))
    written.append(out / "frames.json")
    return written
