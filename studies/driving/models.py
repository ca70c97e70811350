"""Each subject's cascade-network model: trained on its demonstrations, the candidates
driven on validation roads, the sound one kept and driven on the test road (cached);
the rules that call a model sound and the driving findings."""

from __future__ import annotations

import functools
import logging
from dataclasses import asdict, dataclass

import numpy as np

from hmmskill.cascade import CascadeNetwork, NetworkCommittee
from hmmskill.worlds.driving import (
    DriveLog,
    ModelDriver,
    Road,
    drive,
    jitter_previous_commands,
    make_driver,
    model_features,
)

from .._app.run import RunContext
from .drives import (
    DRIVE_CODE,
    demonstrations,
    reference_drive,
    validation_references,
    validation_road_seeds,
)
from .settings import DrivingSettings

log = logging.getLogger(__name__)

#: A sound model: on a road, at least this share of its driver's mean
#: speed, and at most this many lane departures per 10 minutes (the drivers have none).
SOUND_SPEED_RATIO = 0.8
SOUND_DEPARTURES = 2
#: The code that makes a trained and tested model, hashed into its cache key.
MODEL_CODE = (*DRIVE_CODE, "hmmskill.cascade", "hmmskill.activations", "hmmskill._ridge",
              "hmmskill._ndekf", "studies.driving.models", "studies.driving.drives", "numba")


@dataclass
class TrainedModel:
    """A subject's kept model, how it was chosen, and its drive on the test road."""

    test: DriveLog
    reference: DriveLog
    arrays: dict

    @property
    def speed_ratio(self) -> float:
        """Mean speed on the test road over the driver's on the same road."""
        return float(self.test.v_eta.mean() / self.reference.v_eta.mean())


def train_model(settings: DrivingSettings, name: str, ctx: RunContext,
                hidden_units: int | None = None,
                prev_states: int | None = None) -> TrainedModel:
    """Train, choose and test the subject's model (see the module notes); cached.

    ``hidden_units`` and ``prev_states`` default to the subject's settings; the model
    selection study varies them.
    """
    driver = settings.drivers[name]
    hidden_units = driver.hidden_units if hidden_units is None else hidden_units
    prev_states = driver.prev_states if prev_states is None else prev_states
    prev_commands = driver.prev_commands
    params = driver.params.build()
    reference = reference_drive(settings, name, ctx)
    seeds = {purpose: ctx.seed_for(f"{purpose}/{name}") for purpose in
             ("samples", "dagger")}
    road_seed = ctx.seed_for(f"road/{name}_model")
    validation_seeds = validation_road_seeds(settings, name, ctx)
    drive_seed = ctx.seed_for(f"drive/{name}_model")
    net_seeds = [ctx.seed_for(f"cascade/{name}/{k}") for k in range(settings.model_candidates)]
    key = {**settings._drive_key(), "driver": asdict(params), "hidden_units": hidden_units,
           "prev_states": prev_states, "prev_commands": prev_commands,
           "perturbation": asdict(settings.demonstrations), "cascade": settings.cascade,
           "train_samples": settings.train_samples, "n_steps": settings.n_steps,
           "validation_minutes": settings.validation_minutes,
           "command_noise": list(settings.command_noise),
           "dagger_iterations": settings.dagger_iterations, "validation": "perturbed",
           "committee": settings.committee,
           "seeds": [road_seed, *validation_seeds, drive_seed, *seeds.values(), *net_seeds]}
    car, task = settings.car.build(), settings.task.build()
    perturbation = settings.demonstrations.build()
    validation_roads = [Road.random(settings.road.build(), seed) for seed in validation_seeds]
    n_validation = settings.steps(settings.validation_minutes)

    def model_driver(net):
        return ModelDriver(net, prev_states, prev_commands)

    def fit(X, Y, seed):
        """A network fitted on (X, Y), and the rows it was fitted on."""
        if max(settings.command_noise) > 0:  # each network its own draw of the noise
            X = jitter_previous_commands(X, prev_states, settings.command_noise,
                                         np.random.default_rng([seed, 1]), prev_commands)
        return CascadeNetwork(n_hidden=hidden_units, random_state=seed,
                              **settings.cascade).fit(X, Y), X

    def refit(X, Y, k):  # candidate k again, on more data (DAgger)
        if k == len(net_seeds):  # each member its own jitter: its rms on the clean rows
            return NetworkCommittee(fit(X, Y, seed)[0] for seed in net_seeds), X
        return fit(X, Y, net_seeds[k])

    def validate(k, net, what):
        ratios, departures, labels = [], 0, []
        for road, reference in zip(validation_roads, references()):
            trial = drive(road, model_driver(net), n_validation, drive_seed,
                          car=car, task=task, perturbation=perturbation)
            ratios.append(trial.v_eta.mean() / reference.v_eta.mean())
            departures += trial.off_road_events
            labels.append(trial.labels)
        log.info("driving: %s drives the validation road%s: %d off-road events, speed "
                 "%s of %s's", what, "s" if len(ratios) > 1 else "", departures,
                 ", ".join(f"{r:.2f}" for r in ratios), name)
        return (*validation_rank(ratios, departures, settings.validation_minutes), k, net,
                ratios, np.array(labels))

    @functools.cache  # read from the cache once, not once per candidate
    def references() -> list[DriveLog]:
        return validation_references(settings, name, ctx)

    def make():
        X, Y = model_features(demonstrations(settings, name, ctx), prev_states, prev_commands)
        rng = np.random.default_rng(seeds["samples"])
        rows = rng.choice(len(X), size=min(settings.train_samples, len(X)), replace=False)
        X, Y = X[rows], Y[rows]
        candidates, nets, fitted_rows = [], [], []
        for k, seed in enumerate(net_seeds):
            log.info("driving: training %s's cascade network %d/%d (%d units, %d inputs, "
                     "%d samples) ...", name, k + 1, len(net_seeds), hidden_units,
                     X.shape[1], len(X))
            net, rows_fitted = fit(X, Y, seed)
            nets.append(net)
            fitted_rows.append(rows_fitted)
            candidates.append(validate(k, net, f"candidate {k + 1}"))
        if settings.committee and len(nets) > 1:
            candidates.append(validate(len(nets), NetworkCommittee(nets),
                                       f"the committee of the {len(nets)} networks"))
            fitted_rows.append(X)  # each member its own jitter: its rms on the clean rows
        *_, chosen, net, _, validation_labels = min(candidates, key=lambda c: c[:5])
        X_fitted = fitted_rows[chosen]
        for iteration in range(settings.dagger_iterations):
            visited = drive(validation_roads[0], model_driver(net), n_validation,
                            seeds["dagger"] + iteration, car=car, task=task,
                            labeller=make_driver(params))
            Xd, Yd = model_features(visited, prev_states, prev_commands)
            X, Y = np.vstack([X, Xd]), np.vstack([Y, Yd])
            net, X_fitted = refit(X, Y, chosen)
            log.info("driving: DAgger iteration %d: %d samples", iteration + 1, len(X))
        members = net.networks if isinstance(net, NetworkCommittee) else [net]
        # on the rows the network was fitted on (with their jittered previous commands)
        rms = np.sqrt(np.mean((net.predict(X_fitted) - Y) ** 2, axis=0))
        # offline evaluation data: the driver's own validation drives, never trained on
        held_out = [model_features(r, prev_states, prev_commands) for r in references()]
        X_held, Y_held = (np.vstack(part) for part in zip(*held_out))
        log.info("driving: %s's model (candidate %d) drives %.1f min on a new road ...",
                 name, chosen + 1, settings.drive_minutes)
        result = drive(Road.random(settings.road.build(), road_seed), model_driver(net),
                       settings.n_steps, drive_seed, car=car, task=task)
        log.info("driving: %s's model done in %.1f s wall, %d off-road events, speed "
                 "%.2f of its driver's", name, result.wall_time, result.off_road_events,
                 result.v_eta.mean() / reference.v_eta.mean())
        return {**result.to_arrays(), "train_rms": rms,
                "activations": np.array(members[0].activations_),
                "history": np.mean([m.history_ for m in members], axis=0),
                "n_inputs": np.array(X.shape[1]), "members": np.array(len(members)),
                "chosen": np.array(chosen),
                # per candidate: its departures, then its speed ratio on each road
                "validation": np.array([[c[2], *c[6]] for c in
                                        sorted(candidates, key=lambda c: c[4])]),
                "validation_labels": validation_labels,
                "held_out_labels": Y_held, "held_out_predictions": net.predict(X_held)}

    arrays = ctx.cache.get_or_make("driving_model", key, make, code=MODEL_CODE)
    return TrainedModel(DriveLog.from_arrays(arrays), reference, arrays)


def is_sound(ratios, departures: int, minutes: float) -> bool:
    """Did a model drive like its driver on roads of ``minutes`` each?

    ``ratios``: its mean speed over its driver's on each road; ``departures``: its lane
    departures on all of them. Sound: ``SOUND_SPEED_RATIO`` of the driver's speed or
    more on every road, at most ``SOUND_DEPARTURES`` per 10 minutes of driving.
    """
    return (min(ratios) >= SOUND_SPEED_RATIO
            and departures * 10 / (len(ratios) * minutes) <= SOUND_DEPARTURES)


def validation_rank(ratios, departures: int, minutes: float) -> tuple:
    """How a candidate drove its validation roads, as a key that sorts the best first.

    First the candidates sound on every road (``is_sound``), then fewer roads driven too
    slowly, fewer departures, and mean speed closest to the driver's.
    """
    slow = sum(r < SOUND_SPEED_RATIO for r in ratios)
    return (not is_sound(ratios, departures, minutes), slow, departures,
            float(np.mean(np.abs(np.subtract(ratios, 1)))))


def driving_findings(table) -> dict[str, bool]:
    """Paper 000's findings on Table 2 (rows: compared drives, columns: the HMMs).

    Rows ``oliver_model`` and ``stan_model`` are needed for the last two.
    """
    findings = {"styles_far_apart":
                max(table.loc["stan", "oliver"], table.loc["oliver", "stan"]) < 0.5}
    if "oliver_model" in table.index:
        findings["models_closer_to_own_driver"] = bool(
            table.loc["oliver_model", "oliver"] > table.loc["oliver_model", "stan"]
            and table.loc["stan_model", "stan"] > table.loc["stan_model", "oliver"])
        findings["calm_model_closer_than_sharp"] = bool(
            table.loc["stan_model", "stan"] > table.loc["oliver_model", "oliver"])
    return findings
