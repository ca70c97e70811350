# hmmskill studies: python -m studies study=NAME scale=paper|smoke [overrides]
defaults:
  - config_schema
  - study: toy
  - scale: paper
  - _self_

seed: 0
cache_dir: outputs/cache
use_cache: true

hydra:
  help:
    app_name: hmmskill
    template: |-
      hmmskill: hidden Markov models of human skill, the two papers' studies and yours.

      Usage: hmmskill study=NAME [scale=paper|smoke] [key=value ...]
             hmmskill --multirun study=A,B seed=0,1,2 [hydra/launcher=joblib|slurm]
             (python -m studies ... is the same command)

      == Studies (study=NAME) ==
        toy              paper 000, section 2.1: Table 1, RMS of three models, Figure 1, sigma
        driving          paper 000, sections 3-4: two drivers, cascade-network models, Table 2
        model_selection  paper 000, section 5: does sigma pick the architecture that drives best?
        sensitivity      paper 000's open choices: sigma against states, levels, window, data
        measures         sigma beside simpler measures on processes of known distance
        calibration      validate's test and its rivals: error rate and power, six families
        sm2_cartesian    paper 001, experiment 1: 100 ORU exchanges ranked by a 1-D HMM on Z
        sm2_joint        paper 001, experiment 2: the same, a 7-stream HMM on the joint angles
        sm2_velocity     paper 001, experiment 3: the same, a 1-D HMM on Z velocity
        benchmark        kernels against hmmlearn, LBG against KMeans, simulator speed
        validate         paper 000 on your files: a two-sample test of your rollouts against your demos
        rank             paper 001 on your files: your recorded operations ranked by score

      == Scale ==
        scale=paper      the papers' sizes (the default)
        scale=smoke      every study within a minute on 2 cores (tests, CI)

      == Your data (study=validate, study=rank: the top-level key data) ==
        data.source=SPEC            a glob ('runs/*.csv'), a folder, a file or a list of them
        +data.compare.NAME=SPEC     validate: a comparison set, named by you (any number)
        data.columns=[a,b]          signals by name (default: every column but the time)
        data.time_column=time       null if the files have none; rates must agree
        data.rate_tolerance=1e-3    relative deviation allowed in the time steps
        data.outlier_ratio=1e6      a sample this many robust spreads from its median is an error (null: accept)
        data.names=[time,a,b]       column names of unnamed .npy / 2-D .npz arrays
        data.skip_short=false       true: skip files shorter than one window
        data.window_seconds=0.32    the encoder's window in seconds (needs the time column)
        data.labels=FILE            rank: CSV of trajectory (file stem), label
        data.good=[smooth]          rank: the label values that count as good
        Files: .csv (with a header), .parquet, .npz, .npy; one file is one trajectory.

      == Other keys ==
        seed=0  cache_dir=outputs/cache  use_cache=true  study.encoder.*  study.hmm.*
        hmmskill study=NAME --cfg job     prints every key of a study with its value

      == Where results go ==
        one run:   outputs/runs/DATE_TIME_STUDY_SCALE_SUFFIX/
        a sweep:   outputs/multirun/DATE_TIME_SUFFIX/ (report.md, summary.csv), a folder per job
        each run:  results.csv (written last), report.md, figures/*.png, recording.rrd
                   (open with: rerun recording.rrd), .hydra/ (the config), study.log
        the cache: outputs/cache/ (simulated data and trained models)
        Paths are relative to the directory you run from.

      == Config groups ==
        study=NAME                  one of the studies above
        scale=paper|smoke           the sizes (conf/scale/)
        hydra/launcher=joblib|slurm|submitit_local   how a --multirun runs its jobs

      Tab completion (bash): eval "$$(hmmskill -sc install=bash)"
      Hydra's own options: hmmskill --hydra-help
  job:
    name: study
    chdir: false
  # ${unique:} is a random suffix: runs started in the same second get folders of their
  # own (studies/_app/runfolder.py); a job folder names its overrides in short form, the
  # shortest values first, made safe for a path.
  run:
    dir: outputs/runs/${now:%Y-%m-%d_%H-%M-%S}_${study.name}_${scale.name}_${unique:}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d_%H-%M-%S}_${unique:}
    subdir: ${job_folder:${hydra.job.num},${study.name},${hydra.overrides.task}}
  callbacks:
    # in this order: the folder is owned before the report is written, freed after
    claim:
      _target_: studies._app.runfolder.ClaimCallback
    report:
      _target_: studies._app.report.ReportCallback
