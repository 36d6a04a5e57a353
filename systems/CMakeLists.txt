# Header-only: every model is __host__ __device__ code shared by the CPU and GPU back ends.
ccmkit_add_module(systems DEPS Eigen3::Eigen)
