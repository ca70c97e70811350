# Every study within a minute on 2 cores, what tests and CI run: each study's sizes are
# in scale/STUDY/smoke.yaml (and the blocks studies share, scale/WORLD/smoke.yaml),
# which its conf/study/STUDY.yaml pulls in.
name: smoke
