//! `mpcgen` command line: a thin front end over [`mpcgen::cli`].

fn main() {
    std::process::exit(mpcgen::cli::main());
}
