"""The learned-planner base: what every planner that acts from a trained weights file shares.

:class:`LearnedPlanner` holds the machinery; a learned planner subclasses it and keeps only what is
its own: its network (:meth:`LearnedPlanner._build`), its observation and its ``act`` (with :meth:`LearnedPlanner.observation`
and :meth:`LearnedPlanner.policy_action`: a broken scan or a non-finite action is a PlannerError).

- the weights path: ``config.weights``, or the shipped file of the planner's ``trained_profile``
  (:func:`barn_eval.agents.weights.shipped_weights`: ``weights_dir/AGENT.pt``, ``weights_dir/gazebo/AGENT.pt``);
  a missing file is a :class:`WeightsError` at construction, naming the command that regenerates it;
- lazy, checked loading at the first ``reset`` (torch is imported only then):
  :func:`barn_eval.agents.weights.load_weights_blob` checks the file's format and required keys (and
  records its hash for the benchmark's run.json); a blob that does not fit the network, or was trained
  at another control rate, is a WeightsError naming the fix;
- the trained-LiDAR check at every ``reset`` (:func:`check_lidar` against :func:`trained_lidar`, the preset
  the weights' training config names: another beam count over the trained field of view reads the same
  angular sectors, planners._sectors; another field of view is refused);
- :meth:`LearnedPlanner.info`, the provenance of the loaded weights;
- the trained-profile variants: ``class XGazeboPlanner(XPlanner, trained_in="gazebo")`` is the same
  planner with the weights trained under the ``gazebo`` simulator profile, registered as ``x_gz`` and
  shown as ``x`` "(gz-trained)" (its own ``name``, ``trained_profile``, ``variant_of`` and ``variant``,
  which barn_eval.results.planner_meta reads from the class itself).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from barn_eval.agents.api import EpisodeContext, Planner, PlannerConfig, PlannerError
from barn_eval.agents.weights import (
    WeightsError,
    load_weights_blob,
    shipped_weights,
    train_command,
    trained_lidar_preset,
    weights_profile,
)
from barn_eval.sim.specs import LidarSpec, lidar_preset

FOV_TOL = 1e-6  # rad, a field of view within this of the trained one is the same
RATE_TOL = 1e-9  # Hz, a control rate within this of the trained one is the same
PROFILE_TAGS = {"gazebo": "gz"}  # a trained-profile variant's name suffix and label: drl_nsuo_gz, "gz-trained"


# --------------------------------------------------------------------------- the trained LiDAR
def trained_lidar(preset: object) -> LidarSpec:
    """The LiDAR a weights file was trained with: its recorded preset name (the ``paper`` one if none)."""
    name = preset if isinstance(preset, str) and preset else "paper"
    try:
        return lidar_preset(name)
    except KeyError as e:
        raise PlannerError(f"the weights were trained with an unknown LiDAR preset: {e.args[0]}") from None


def describe(lidar: LidarSpec, n_beams: int | None = None) -> str:
    n = lidar.n_beams if n_beams is None else int(n_beams)
    return f"{n} beams over {math.degrees(lidar.fov):g} deg"


def check_lidar(who: str, trained: LidarSpec, lidar: LidarSpec, n_sectors: int,
                trained_beams: int | None = None) -> None:
    """Raise PlannerError unless ``lidar`` covers the trained field of view with >= n_sectors beams."""
    sector_deg = math.degrees(trained.fov) / n_sectors
    what = (f"{who}: trained with a LiDAR of {describe(trained, trained_beams)} read as {n_sectors} "
            f"sectors of {sector_deg:g} deg; this episode's LiDAR has {describe(lidar)}")
    if abs(float(lidar.fov) - float(trained.fov)) > FOV_TOL:
        raise PlannerError(f"{what}: its field of view differs from the trained "
                           f"{math.degrees(trained.fov):g} deg; run with a {math.degrees(trained.fov):g} deg "
                           f"LiDAR (any beam count >= {n_sectors}) or retrain")
    if lidar.n_beams < n_sectors:
        raise PlannerError(f"{what}: fewer beams than the {n_sectors} sectors; run with at least "
                           f"{n_sectors} beams or retrain")


# --------------------------------------------------------------------------- the config
@dataclass(frozen=True)
class LearnedConfig(PlannerConfig):
    """The fields every learned planner has; a subclass adds its own after them."""

    control_rate: float = field(default=5.0, metadata={
        "help": "Hz, the rate the policy was trained at (the weights file must agree)"})
    weights: str = field(default="", metadata={
        "help": "path of the .pt weights file; '' = the shipped planners/PLANNER/weights/AGENT.pt "
                "(trained under another profile, e.g. gazebo: weights/gazebo/AGENT.pt)"})

    def validate(self) -> None:
        if not (math.isfinite(self.control_rate) and self.control_rate > 0):
            raise ValueError(f"control_rate must be a positive number of Hz, got {self.control_rate!r}")


# --------------------------------------------------------------------------- the planner
class LearnedPlanner(Planner):
    """Base of the planners that act from a trained weights file (see the module docstring).

    Class attributes a subclass sets, beside :class:`Planner`'s:
        agent: the trained agent (``barn-eval train AGENT``), the shipped file's stem.
        weights_dir: the folder of the shipped weights.
        weights_format: the ``format`` the weights file must carry.
        weights_keys: the keys it must hold (``control_rate`` among them: the rate is checked).
        network: how errors name the network (``"the E2E actor"``).
        trained_profile: the simulator profile its shipped weights were trained in (``ideal``; a
            ``trained_in=`` variant sets it).

    A subclass implements :meth:`_build` (the network from the blob) and :meth:`_lidar_sectors`, and
    extends :meth:`reset` for its own per-episode state.
    """

    Config: ClassVar[type[PlannerConfig]] = LearnedConfig
    learned: ClassVar[bool] = True
    default_control_rate: ClassVar[float] = 5.0
    agent: ClassVar[str] = ""
    weights_dir: ClassVar[Path] = Path()
    weights_format: ClassVar[str] = ""
    weights_keys: ClassVar[tuple[str, ...]] = ("control_rate",)
    network: ClassVar[str] = "the network"
    trained_profile: ClassVar[str] = "ideal"

    def __init_subclass__(cls, *, trained_in: str | None = None, **kwargs):
        """``trained_in=PROFILE``: the variant of the parent planner whose weights were trained under PROFILE."""
        super().__init_subclass__(**kwargs)
        if trained_in is None:
            return
        base = cls.__mro__[1]
        tag = PROFILE_TAGS.get(trained_in, trained_in)
        if "name" not in vars(cls):
            cls.name = f"{base.name}_{tag}"
        cls.trained_profile = trained_in
        cls.variant_of = base.name  # shown as the base planner, "(gz-trained)" (barn_eval.results.planner_meta)
        cls.variant = f"{tag}-trained"

    def __init__(self, config: PlannerConfig | None = None):
        super().__init__(config)
        self.weights_path = Path(self.config.weights) if self.config.weights else (
            shipped_weights(self.weights_dir, self.agent, self.trained_profile))
        if not self.weights_path.is_file():
            raise WeightsError(f"{self.weights_path}: no such weights file for {self.name}; {self._regen_hint()}")
        self._blob: dict | None = None

    # -- the weights ---------------------------------------------------------
    def _regen(self) -> str:
        """The command that regenerates the weights file (its profile's: weights/gazebo/ gets --profile gazebo)."""
        return train_command(self.agent, weights_profile(self.weights_path, self.trained_profile))

    def _regen_hint(self) -> str:
        return f"regenerate it with {self._regen()}"

    def weights_error(self, problem: str) -> WeightsError:
        """A WeightsError about the loaded file: "PATH: PROBLEM; regenerate it with ..."."""
        return WeightsError(f"{self.weights_path}: {problem}; {self._regen_hint()}")

    def _build(self, blob: dict):
        """The network (a torch module) from the checked blob; set what ``act`` needs on ``self``.
        TypeError, ValueError, RuntimeError, KeyError become "weights do not fit NETWORK"; raise
        :meth:`weights_error` for a mismatch of your own."""
        raise NotImplementedError

    def _load(self) -> None:
        import torch

        blob = load_weights_blob(self.weights_path, self.weights_format, self.weights_keys, self._regen())
        try:
            net = self._build(blob)
        except WeightsError:
            raise
        except (TypeError, ValueError, RuntimeError, KeyError) as e:
            raise self.weights_error(f"weights do not fit {self.network} "
                                     f"({(str(e).splitlines() or [''])[0][:160]})") from None
        trained = float(blob["control_rate"])
        if abs(trained - self.control_rate) > RATE_TOL:
            raise WeightsError(f"{self.weights_path}: trained at {trained:g} Hz, configured control_rate "
                               f"{self.control_rate:g} Hz; set control_rate={trained:g}")
        net.eval()
        torch.set_num_threads(1)  # a batch-1 forward pass of a small network: threads only cost
        self._torch, self._blob = torch, blob
        self._trained_lidar = trained_lidar(trained_lidar_preset(blob))

    # -- the episode ---------------------------------------------------------
    def _lidar_sectors(self) -> tuple[int, int | None]:
        """(angular sectors the network reads, beam count of the trained scan or None: the trained LiDAR's)."""
        raise NotImplementedError

    def reset(self, ctx: EpisodeContext) -> None:
        """Load the weights (first call) and check this episode's LiDAR against the trained one."""
        super().reset(ctx)
        if self._blob is None:
            self._load()
        # another beam count over the trained field of view reads the same angular sectors
        check_lidar(f"{self.name} ({self.weights_path})", self._trained_lidar, ctx.lidar, *self._lidar_sectors())

    # -- acting --------------------------------------------------------------
    def observation(self, fn, *args) -> np.ndarray:
        """``fn(*args)``, this step's network input; a ValueError (a broken scan: NaN, too few beams) becomes
        a PlannerError naming the planner."""
        try:
            return fn(*args)
        except ValueError as e:
            raise PlannerError(f"{self.name}: {e}") from None

    def policy_action(self, head, x: np.ndarray) -> np.ndarray:
        """The network's action on one observation ``x``: ``head`` (its action method) on the batch of one,
        without gradients, as numpy; a non-finite action is a PlannerError."""
        with self._torch.no_grad():
            a = head(self._torch.from_numpy(x)[None])[0].numpy()
        if not np.all(np.isfinite(a)):
            raise PlannerError(f"{self.name}: the network produced a non-finite action {a}")
        return a

    def info(self) -> dict:
        """Provenance of the loaded weights (after the first reset)."""
        if self._blob is None:
            return {"weights": str(self.weights_path)}
        return {"weights": str(self.weights_path), "meta": json.loads(self._blob.get("meta", "{}"))}


__all__ = ["LearnedConfig", "LearnedPlanner", "WeightsError", "check_lidar", "describe", "trained_lidar"]
