"""The graph-level tests of the workspace (the repository's top-level test/: real nodes over DDS, the recorder, the
live view, the README's terminals) as a package, so `colcon test` runs them as `make test` does (setup.cfg)."""
