# The figures of `suturebox eval reconstruction` (firmware_like/reconstruction_metrics.hpp).
sb_add_test(test_reconstruction_metrics SOURCES test_reconstruction_metrics.cpp LIBS sb::eval_metrics sb::geometry)
