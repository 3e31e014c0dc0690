"""Built-in AO methods, one folder each (installed as the package ``aobench_methods``)."""
