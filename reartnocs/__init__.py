"""ReArtNOCS: the paper's part-level pose estimator, trained on reart-data shards (CPU torch).

Modules: :mod:`~reartnocs.data` (shards -> per-instance point clouds and labels),
:mod:`~reartnocs.pointnet2` (PointNet++ in plain torch), :mod:`~reartnocs.model` (the network),
:mod:`~reartnocs.loss` (the multi-task loss), :mod:`~reartnocs.pose` (RANSAC-Umeyama part poses and
the kinematically constrained refinement), :mod:`~reartnocs.train` (training, checkpoints,
evaluation), the RGB-D detector :mod:`~reartnocs.detector` (with :mod:`~reartnocs.boxes`) and
:mod:`~reartnocs.detector_pipeline` (detections -> poses, predictions from raw frames), and
:mod:`~reartnocs.cli` (``reartnocs train|eval|oracle|train-detector|detect|predict``). torch is the optional extra
``[model]``; :mod:`~reartnocs.pose` and the crop functions of :mod:`~reartnocs.data` need only numpy
and scipy. ``docs/reartnocs.md`` has the label definitions, the configs and the commands.
"""
