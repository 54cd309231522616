//! shaketable message types shared by every process (filled in by the pipeline issue, #4).
