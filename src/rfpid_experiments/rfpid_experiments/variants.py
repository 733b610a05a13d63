"""Controller variants as data: ``config/variants.yaml`` and the tuned files of ``config/tuned/``.

A variant is one of the paper's three controllers (``pid``, ``fpid``, ``rfpid``) plus parameter
overrides per node and the tuned parameters ``rfpid tune`` found for it, so an ablation
(a constant Jacobian, frozen adaptation, feed-forward) is an entry of the file, never a code
path. :func:`parameter_layers` gives what a flight of a variant lays over the parameter files,
in order: the variant's overrides, then its tuned file.

An installed controller plug-in (:mod:`rfpid_control.controller_plugins`) that the file does not
name is a variant too (:func:`plugin_variant`): gain source pid, its law in the loops it has, its
tuned file ``config/tuned/<name>.yaml`` and the plug-in's own tuning space.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from rfpid_common.config_files import ConfigFileError, read_yaml
from rfpid_common.parameter_spec import flatten
from rfpid_control import controller_plugins
from rfpid_control.controller_plugins import LOOPS, PluginError
from rfpid_control.gain_schedule import CONTROLLERS
from rfpid_control.position_loop import SPECS as POSITION_LOOP_SPECS

VARIANTS_FILE = "variants.yaml"
DEFAULT_LAW = next(s.default for s in POSITION_LOOP_SPECS if s.name == "law")
TUNED_DIR = "tuned"
NODES = ("plant", "trajectory", "position_loop", "attitude_loop")
# Element groups of vector parameters in a tuning space: axes (x, y, z) and gain triples (kp, ki, kd).
ELEMENT_GROUPS = {"xy": (0, 1), "z": (2,), "x": (0,), "y": (1,), "p": (0,), "i": (1,), "d": (2,)}


@dataclass(frozen=True)
class SearchDimension:
    """One tuned quantity: ``key`` ("node.parameter"), the vector elements it sets (None: a
    scalar), its bounds and whether it is searched on a log scale."""

    key: str
    elements: tuple[int, ...] | None
    low: float
    high: float
    log: bool

    @property
    def name(self) -> str:
        group = next((g for g, e in ELEMENT_GROUPS.items() if e == self.elements), None)
        return self.key if self.elements is None else f"{self.key}.{group}"


@dataclass(frozen=True)
class Variant:
    name: str
    controller: str                                  # pid | fpid | rfpid
    overrides: dict[str, dict[str, Any]]             # node → flattened parameters
    tuned: str | None                                # stem of config/tuned/<tuned>.yaml
    tune_base: str | None                            # variant whose tuned values a search starts from
    tune_space: tuple[SearchDimension, ...]


def _dimension(where: str, key: str, spec) -> list[SearchDimension]:
    def bounds(elements, value) -> SearchDimension:
        ok = isinstance(value, list) and len(value) in (2, 3) and all(isinstance(v, (int, float)) for v in value[:2]) \
            and (len(value) == 2 or value[2] == "log") and value[0] < value[1] and (len(value) == 2 or value[0] > 0)
        if not ok:
            raise ConfigFileError(f"{where}: {key}: expected [low, high] or [low, high, log] with low < high "
                                  f"(and low > 0 on a log scale), got {value!r}")
        return SearchDimension(key, elements, float(value[0]), float(value[1]), len(value) == 3)

    if isinstance(spec, Mapping):
        out = []
        for group, value in spec.items():
            if group not in ELEMENT_GROUPS:
                raise ConfigFileError(f"{where}: {key}: unknown element group {group!r} "
                                      f"(expected one of {', '.join(ELEMENT_GROUPS)})")
            out.append(bounds(ELEMENT_GROUPS[group], value))
        return out
    return [bounds(None, spec)]


def _node_sections(where: str, overrides: Any) -> dict[str, dict[str, Any]]:
    if overrides is None:
        return {}
    if not isinstance(overrides, Mapping):
        raise ConfigFileError(f"{where}: expected a mapping of node names to parameters")
    out = {}
    for node, params in overrides.items():
        if node not in NODES or not isinstance(params, Mapping):
            raise ConfigFileError(f"{where}: {node}: expected one of {', '.join(NODES)} mapping to parameters")
        out[node] = flatten(params)
    return out


def load_variants(config_dir: Path) -> dict[str, Variant]:
    """Every variant of ``config_dir/variants.yaml``, checked; ConfigFileError names file and key."""
    path = Path(config_dir) / VARIANTS_FILE
    data = read_yaml(path)
    if not isinstance(data, Mapping) or not data:
        raise ConfigFileError(f"{path}: expected a mapping of variant names to their definitions")
    variants = {}
    for name, body in data.items():
        where = f"{path}: {name}"
        if not isinstance(body, Mapping) or set(body) - {"controller", "overrides", "tuned", "tune"}:
            raise ConfigFileError(f"{where}: expected keys controller, overrides, tuned, tune")
        if body.get("controller") not in CONTROLLERS:
            raise ConfigFileError(f"{where}: controller: must be one of {', '.join(CONTROLLERS)} "
                                  f"(got {body.get('controller')!r})")
        tune = body.get("tune") or {}
        if not isinstance(tune, Mapping) or set(tune) - {"base", "space"}:
            raise ConfigFileError(f"{where}: tune: expected keys base and space")
        space = [d for key, spec in (tune.get("space") or {}).items()
                 for d in _dimension(f"{where}: tune.space", key, spec)]
        variants[str(name)] = Variant(str(name), body["controller"],
                                      _node_sections(f"{where}: overrides", body.get("overrides")),
                                      body.get("tuned"), tune.get("base"), tuple(space))
    for v in variants.values():
        if v.tune_base is not None and v.tune_base not in variants:
            raise ConfigFileError(f"{path}: {v.name}: tune.base: unknown variant {v.tune_base!r}")
    return variants


def plugin_variant(name: str) -> Variant | None:
    """The variant of the installed controller plug-in ``name`` (None when none is installed under
    that name; ConfigFileError with the plug-in's line when it is broken)."""
    entry = controller_plugins.installed().get(name)
    if entry is None or name == DEFAULT_LAW:
        return None
    try:
        plugin = controller_plugins.plugin(name)
        where = f"plug-in {name}: tuning_space"
        space = [d for key, spec in plugin.tuning_space.items() for d in _dimension(where, key, spec)]
    except (PluginError, ConfigFileError) as err:
        raise ConfigFileError(f"controller: {err}") from None
    overrides = {f"{loop}_loop": {"law": name} for loop in LOOPS if plugin.law(loop) is not None}
    return Variant(name, "pid", overrides, name, None, tuple(space))


def plugin_names(config_dir: Path) -> list[str]:
    """The installed plug-ins that are variants of their own: not named by config/variants.yaml,
    and not the default law (``cascade``, which pid, fpid and rfpid fly)."""
    named = set(load_variants(config_dir)) | {DEFAULT_LAW}
    return [n for n in controller_plugins.installed() if n not in named]


def variant(config_dir: Path, name: str) -> Variant:
    """Variant ``name`` of ``config_dir/variants.yaml``, else the installed plug-in of that name."""
    variants = load_variants(config_dir)
    if name in variants:
        return variants[name]
    found = plugin_variant(name)
    if found is None:
        raise ConfigFileError(f"controller: unknown controller {name!r} (variants of "
                              f"{Path(config_dir) / VARIANTS_FILE}: {', '.join(variants)}; controller plug-ins: "
                              f"{', '.join(plugin_names(config_dir)) or 'none'})")
    return found


def tuned_path(config_dir: Path, name: str) -> Path:
    return Path(config_dir) / TUNED_DIR / f"{name}.yaml"


@dataclass(frozen=True)
class TunedFile:
    path: Path
    provenance: dict[str, Any]
    parameters: dict[str, dict[str, Any]]           # node → flattened parameters


def load_tuned(config_dir: Path, name: str | None) -> TunedFile | None:
    """The tuned file ``config/tuned/<name>.yaml``, or None when there is none."""
    if name is None:
        return None
    path = tuned_path(config_dir, name)
    if not path.exists():
        return None
    data = read_yaml(path)
    if not isinstance(data, Mapping) or set(data) != {"provenance", "parameters"}:
        raise ConfigFileError(f"{path}: expected exactly the keys provenance and parameters")
    return TunedFile(path, dict(data["provenance"] or {}), _node_sections(f"{path}: parameters", data["parameters"]))


def parameter_layers(config_dir: Path, v: Variant,
                     use_tuned: bool = True) -> list[tuple[Path | str, dict[str, dict[str, Any]]]]:
    """What a flight of ``v`` lays over the parameter files: its overrides, then its tuned values."""
    layers: list[tuple[Path | str, dict[str, dict[str, Any]]]] = []
    if v.overrides:
        layers.append((f"{Path(config_dir) / VARIANTS_FILE} (variant {v.name})", v.overrides))
    tuned = load_tuned(config_dir, v.tuned) if use_tuned else None
    if tuned is not None:
        layers.append((tuned.path, tuned.parameters))
    return layers


def dotted_overrides(overrides: Mapping[str, Any] | None) -> dict[str, dict[str, Any]]:
    """``{"position_loop.rbf.eta_p": 10.0}`` → ``{"position_loop": {"rbf.eta_p": 10.0}}`` (the
    first part names the node)."""
    out: dict[str, dict[str, Any]] = {}
    for key, value in (overrides or {}).items():
        node, _, name = str(key).partition(".")
        if node not in NODES or not name:
            raise ConfigFileError(f"overrides: {key}: expected <node>.<parameter> with node one of {', '.join(NODES)}")
        out.setdefault(node, {})[name] = value
    return out


def tuning_note(tuned: Mapping[str, TunedFile | None], config_dir: Path) -> str:
    """A report paragraph: which tuned file each controller flew, with its protocol, or "untuned"."""
    lines = ["Controller parameters: each variant flies its tuned file of `config/tuned/`, found by "
             "`rfpid tune` on the training routes only (never a test route), or the values of "
             "`config/controller.yaml` where it has none.", ""]
    for name, file in tuned.items():
        if file is None:
            plugin = name in controller_plugins.installed()
            lines.append(f"- {name}: **untuned** (config/controller.yaml values"
                         + (", its law's parameters at their defaults)" if plugin else ")"))
            continue
        p = file.provenance
        lines.append(f"- {name}: "
                     f"`{file.path.relative_to(config_dir) if file.path.is_relative_to(config_dir) else file.path}`"
                     f" — {p.get('budget_trials')} trials on {', '.join(p.get('routes', []))}, seeds "
                     f"{', '.join(map(str, p.get('seeds', [])))}, objective {p.get('best_objective', float('nan')):.4f}"
                     f" (start {p.get('start_objective', float('nan')):.4f}); {p.get('code_version', '')}")
    return "\n".join(lines) + "\n"
