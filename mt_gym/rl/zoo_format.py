"""rl-baselines3-zoo's file formats, read without running code and written as the zoo writes.

The zoo stores a run's hyperparameters (``{env}/config.yml``) and its command-line arguments
(``{env}/args.yml``) as ``yaml.dump`` of an ``OrderedDict``, which carries the tag
``!!python/object/apply:collections.OrderedDict``, and reads them back with
``yaml.UnsafeLoader``. Its hyperparameter files give ``policy_kwargs`` (and may give
``normalize``) as Python source, ``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"``, which it
``eval`` s. mt_gym reads the same files with :class:`ZooLoader`, a ``yaml.SafeLoader`` that
understands that one tag and nothing else, and parses the Python strings with
:func:`parse_python_kwargs`, which accepts literals, ``dict(...)`` calls and the names of
``torch.nn`` activation classes only: a file can configure an agent, never run code.
"""

from __future__ import annotations

import ast
from collections import OrderedDict
from pathlib import Path
from typing import Any

import yaml

__all__ = ["dump_zoo_yaml", "load_zoo_yaml", "parse_python_kwargs", "python_kwargs_source",
           "ZOO_TRAIN_ARGS"]

#: ``torch.nn`` activation classes a ``policy_kwargs`` string may name (``nn.Tanh``).
ACTIVATION_CLASSES = ("Tanh", "ReLU", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid", "Softplus")
#: Lower-case names a plain-mapping ``policy_kwargs.activation_fn`` may give -> the class name.
ACTIVATIONS = {**{c.lower(): c for c in ACTIVATION_CLASSES}, "leaky_relu": "LeakyReLU"}
#: The arguments of rl-baselines3-zoo 2.9's ``train.py`` with their defaults, as its
#: ``args.yml`` lists them (``tests/test_rl_zoo3_and_sb3.py`` checks the key set against a real zoo run).
ZOO_TRAIN_ARGS: dict[str, Any] = {
    "algo": "ppo", "conf_file": None, "device": "auto", "env": "CartPole-v1",
    "env_kwargs": None, "eval_env_kwargs": None, "eval_episodes": 5, "eval_freq": 25000,
    "gym_packages": [], "hyperparams": None, "log_folder": "logs", "log_interval": -1,
    "max_total_trials": None, "n_eval_envs": 1, "n_evaluations": None, "n_jobs": 1,
    "n_startup_trials": 10, "n_timesteps": -1, "n_trials": 500, "no_optim_plots": False,
    "num_threads": -1, "optimization_log_path": None, "optimize_hyperparameters": False,
    "progress": False, "pruner": "median", "sampler": "tpe", "save_freq": -1,
    "save_replay_buffer": False, "seed": -1, "storage": None, "study_name": None,
    "tensorboard_log": "", "track": False, "trained_agent": "", "trial_id": None,
    "truncate_last_trajectory": True, "uuid": False, "vec_env": "dummy", "verbose": 1,
    "wandb_entity": None, "wandb_group": None, "wandb_project_name": "sb3", "wandb_tags": [],
}
_ORDERED_DICT_TAG = "tag:yaml.org,2002:python/object/apply:collections.OrderedDict"


class ZooLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` plus the zoo's ``OrderedDict`` tag (read as a plain ``dict``)."""


def _ordered_dict(loader: ZooLoader, node: yaml.Node) -> dict[str, Any]:
    if not isinstance(node, yaml.SequenceNode):  # as construct_sequence itself refuses it
        raise yaml.constructor.ConstructorError(
            None, None, f"expected a sequence node, but found {type(node).__name__}", node.start_mark)
    (pairs,) = loader.construct_sequence(node, deep=True)
    try:
        return {key: value for key, value in pairs}
    except (TypeError, ValueError):
        raise yaml.constructor.ConstructorError(
            None, None, "an OrderedDict must be a list of [key, value] pairs", node.start_mark
        ) from None


ZooLoader.add_constructor(_ORDERED_DICT_TAG, _ordered_dict)


def load_zoo_yaml(path: str | Path) -> Any:
    """A zoo ``config.yml`` / ``args.yml`` (or any safe YAML file), without unsafe tags.

    Raises
    ------
    ValueError
        If the file is not valid YAML or uses another Python tag; the message names the file.
    """
    try:
        return yaml.load(Path(path).read_text(encoding="utf-8"), Loader=ZooLoader)  # noqa: S506
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not a readable zoo YAML file ({exc})") from None


def dump_zoo_yaml(data: dict[str, Any], path: str | Path) -> None:
    """Write ``data`` as the zoo does: an ``OrderedDict`` with sorted keys (its
    ``ExperimentManager._save_config``), so that ``rl_zoo3.enjoy`` reads it."""
    from ..outputs import write_text_atomic

    ordered = OrderedDict((key, data[key]) for key in sorted(data))
    write_text_atomic(path, yaml.dump(ordered))


def parse_python_kwargs(source: str, field: str) -> dict[str, Any]:
    """The mapping written as Python in a zoo file, e.g.
    ``"dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0)"`` or
    ``"{'norm_obs': True}"``; activation classes come back as their names (``"Tanh"``).

    Only literals, ``dict(...)`` with keyword arguments and ``nn.<activation>`` are accepted.

    Raises
    ------
    ValueError
        Naming ``field`` and the construct that is not allowed.

    Examples
    --------
    >>> parse_python_kwargs("dict(net_arch=dict(pi=[64], vf=[64]), activation_fn=nn.ReLU)",
    ...                     "policy_kwargs")
    {'net_arch': {'pi': [64], 'vf': [64]}, 'activation_fn': 'ReLU'}
    """
    try:
        tree = ast.parse(source.strip(), mode="eval")
    except SyntaxError:
        raise ValueError(f"{field}: {source!r} is not a Python expression") from None
    value = _literal(tree.body, field)
    if not isinstance(value, dict):
        raise ValueError(f"{field}: {source!r} must be a dict(...) or {{...}} mapping")
    return value


def _literal(node: ast.AST, field: str) -> Any:
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, str, bool,
                                                                  type(None))):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        operand = _literal(node.operand, field)
        if isinstance(operand, (int, float)) and not isinstance(operand, bool):
            return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, (ast.List, ast.Tuple)):
        items = [_literal(e, field) for e in node.elts]
        return items if isinstance(node, ast.List) else tuple(items)
    if isinstance(node, ast.Dict) and all(k is not None for k in node.keys):
        return {_literal(k, field): _literal(v, field) for k, v in zip(node.keys, node.values,
                                                                         strict=True)
                if k is not None}  # none is (the test above): the narrowing for the checker
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" \
            and not node.args and all(k.arg is not None for k in node.keywords):
        return {k.arg: _literal(k.value, field) for k in node.keywords}
    if isinstance(node, ast.Attribute) and node.attr in ACTIVATION_CLASSES and (
            (isinstance(node.value, ast.Name) and node.value.id == "nn")
            or (isinstance(node.value, ast.Attribute) and node.value.attr == "nn"
                and isinstance(node.value.value, ast.Name)
                and node.value.value.id in ("th", "torch"))):
        return node.attr
    raise ValueError(f"{field}: {ast.unparse(node)!r} is not allowed (only literals, dict(...) "
                     f"and nn.<activation> with one of {list(ACTIVATION_CLASSES)})")


def python_kwargs_source(value: dict[str, Any], activations: tuple[str, ...] = ("activation_fn",),
                         ) -> str:
    """The zoo's Python form of a mapping: ``dict(k=v, ...)``, with the values of the keys
    ``activations`` written as ``nn.<name>``; the inverse of :func:`parse_python_kwargs`.

    >>> python_kwargs_source({"net_arch": [64, 64], "activation_fn": "Tanh"})
    'dict(net_arch=[64, 64], activation_fn=nn.Tanh)'
    """
    parts = []
    for key, item in value.items():
        if key in activations and isinstance(item, str):
            if item not in ACTIVATION_CLASSES:
                raise ValueError(f"{key}: {item!r} is not one of {list(ACTIVATION_CLASSES)}")
            parts.append(f"{key}=nn.{item}")
        elif isinstance(item, dict):
            parts.append(f"{key}={python_kwargs_source(item, activations)}")
        else:
            parts.append(f"{key}={item!r}")
    return f"dict({', '.join(parts)})"
