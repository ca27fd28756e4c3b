"""The benchmarks: one runner, ``python -m benchmarks NAME [ARGS] [--quick]``
(``python -m benchmarks --list`` lists them). Each benchmark is a module here with a
``main(argv)``; its docstring says what it measures and where its figures are recorded.
"""
