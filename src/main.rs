//! The `demdeck` command line.

fn main() {
    println!("demdeck");
}
