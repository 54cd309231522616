//! End-to-end tests of shaketable: they start the real binaries (see tests/README.md).
