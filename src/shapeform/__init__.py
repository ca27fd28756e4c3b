"""shapeform: multi-agent shape formation (simulator, learners, baselines, studies)."""

__version__ = "0.1.0"
