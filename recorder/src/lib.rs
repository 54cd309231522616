//! MCAP recorder and replay of the shaketable pipeline (lands with issue #5).
