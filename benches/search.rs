//! Benchmarks (divan): `cargo bench --no-default-features`.

fn main() {
    divan::main();
}
