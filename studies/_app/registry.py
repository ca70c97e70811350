"""Every study, by name, and how Hydra learns their schemas.

A study is a module with ``run(study, ctx)`` and ``blueprint(study=None)`` (the
recording's layout, which may follow the study's settings), and a schema class. Its
name is also the name of its ``conf/study/NAME.yaml``.
"""

from __future__ import annotations

import dataclasses
import importlib
import typing
from dataclasses import dataclass, field
from functools import cache
from typing import Callable

from hydra.core.config_store import ConfigStore

from .config import Config, require

#: name -> "module:schema class"
STUDIES = {
    "toy": "studies.toy.study:ToyStudy",
    "driving": "studies.driving.study:DrivingStudy",
    "model_selection": "studies.driving.model_selection:ModelSelectionStudy",
    "sensitivity": "studies.sigma.sensitivity:SensitivityStudy",
    "measures": "studies.sigma.measures:MeasuresStudy",
    "calibration": "studies.sigma.calibration:CalibrationStudy",
    "sm2_cartesian": "studies.sm2.study:Sm2Cartesian",
    "sm2_joint": "studies.sm2.study:Sm2Joint",
    "sm2_velocity": "studies.sm2.study:Sm2Velocity",
    "benchmark": "studies.benchmark.study:BenchmarkStudy",
    "validate": "studies.own_data.validate:ValidateStudy",
    "rank": "studies.own_data.rank:RankStudy",
}


@dataclass(frozen=True)
class Study:
    """One registered study: its settings' type and what its module gives the app."""

    name: str
    schema: type
    run: Callable
    blueprint: Callable
    #: the results' value column: "reproduced" for the papers, "value" for own data
    value_column: str = "reproduced"
    #: extra tables of a sweep's report: rows -> [(title, DataFrame)], or None
    summary_tables: Callable | None = None


@cache
def all_studies() -> dict[str, Study]:
    """Every study in ``STUDIES``, its module imported."""
    found = {}
    for name, target in STUDIES.items():
        module_name, schema_name = target.split(":")
        module = importlib.import_module(module_name)
        schema = getattr(module, schema_name)
        if schema.name != name:  # its YAML, its run folder and its rows go by the name
            raise TypeError(f"STUDIES[{name!r}] = {target!r}: its schema's name is "
                            f"{schema.name!r}, not {name!r}")
        found[name] = Study(name, schema, module.run, module.blueprint,
                            getattr(module, "VALUE_COLUMN", "reproduced"),
                            getattr(module, "summary_tables", None))
    return found


def data_type(schema: type) -> type | None:
    """The type of an own-data study's ``data`` block, or None for the papers' studies."""
    if not any(f.name == "data" for f in dataclasses.fields(schema)):
        return None
    return typing.get_type_hints(schema)["data"]


def _composed_type(schema: type) -> type:
    """The study's schema as Hydra composes it: an own-data study's ``data`` block is
    left out, since it lives at the top level (``data.KEY=...``, a key of its own that
    completion and ``--cfg job`` show); ``settings`` puts it back."""
    if data_type(schema) is None:
        return schema
    hints = typing.get_type_hints(schema)
    fields = [(f.name, hints[f.name],
               field(default=f.default) if f.default is not dataclasses.MISSING
               else field(default_factory=f.default_factory))
              for f in dataclasses.fields(schema) if f.name != "data"]
    return dataclasses.make_dataclass(schema.__name__, fields)


def settings(schema: type, config: Config):
    """The study's typed settings from the converted config: for an own-data study,
    its schema built again with the top-level ``data`` block, which runs its checks."""
    if data_type(schema) is None:
        require(config.data is None, "data", config.data,
                f"left out: study {config.study.name} reads no files (data is for the "
                "own-data studies: " + ", ".join(own_data_studies()) + ")")
        return config.study
    values = {f.name: getattr(config.study, f.name) for f in dataclasses.fields(config.study)}
    return schema(**values, data=config.data)


def own_data_studies() -> list[str]:
    """The studies that read a user's files (``data.*``)."""
    return [name for name, study in all_studies().items()
            if data_type(study.schema) is not None]


def register() -> None:
    """Store the primary schema and each study's (``schema/study/NAME``, and an own-data
    study's ``schema/data/NAME``) for Hydra."""
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)
    for name, study in all_studies().items():
        cs.store(group="schema/study", name=name, node=_composed_type(study.schema))
        if data_type(study.schema) is not None:
            cs.store(group="schema/data", name=name, node=data_type(study.schema))
