//! LMS resonance detector and notch design of the shaketable pipeline (the algorithm lands with issue #3).
