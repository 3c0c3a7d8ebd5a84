"""teachermodel.training."""
