//! Build script of the binding: without the `extension-module` feature (`cargo test`) the
//! binary links libpython, so give it the rpath of the interpreter's library directory.

fn main() {
    pyo3_build_config::add_libpython_rpath_link_args();
}
