"""The examples shipped with calcgraph, as package data (``calcgraph.examples``): the paper's
6-DOF robot, the locomotion mechanism, the example URDFs (``robots/``) and the study
(``studies/``). ``calcgraph build paper_6dof`` finds them by name: see :mod:`calcgraph.bundled`."""
