"""Experiments: the paper's case study (:mod:`.casestudy`), its run folder (:mod:`.run`) and configs."""
