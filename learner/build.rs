//! Links libtorch so the binary runs without LD_LIBRARY_PATH an rpath to the
//! venv's torch/lib and `--no-as-needed -ltorch` so libtorch_cuda loads where there is a GPU.
fn main() {
    if let Some(p) = std::env::var_os("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath={}", p.to_string_lossy());
    }
    println!("cargo:rustc-link-arg=-Wl,--no-as-needed");
    println!("cargo:rustc-link-arg=-ltorch");
}
