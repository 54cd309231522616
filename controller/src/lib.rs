//! TVC controller and notch cascade of the shaketable pipeline (the algorithm lands with issue #3).
