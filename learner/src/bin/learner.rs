fn main() {
    println!("torch threads={} cuda={}", tch::get_num_threads(), tch::Cuda::is_available());
}
