"""mfdopt: a workbench for semi-active structural control with the Modified Friction Device."""

__version__ = "0.1.0"
