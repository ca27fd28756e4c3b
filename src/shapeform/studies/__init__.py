"""The paper's studies, one module each (``shapeform study ...`` runs them):

- ``table1``: Tables I-II, each shape trained within its time and evaluated before and
  after, and the report of those run folders;
- ``consistency``: Fig. 5, groups of each method trained on square4 in 7x7, one box per
  group;
- ``obstacles``: Figs. 6-7, trained groups and an untrained one in the empty world and in
  five obstacle worlds they never saw;
- ``modelbased``: section V-C, Dec-POMDP planners against a learned memoryless policy.

What they share: ``frame`` (a study is plan -> jobs -> results -> render, run by
``frame.run``), ``groups`` (the methods, the task, training and evaluating one group) and
``reporting`` (how a study is written: CSV, markdown, bootstrap intervals, HTML). Their
figures are ``shapeform.figures``'.
"""
