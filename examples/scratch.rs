fn main() {
    let p = std::env::args().nth(1).unwrap();
    match afsmc::study::Study::from_file(std::path::Path::new(&p)) {
        Ok(s) => println!("{}", s.resolved_toml()),
        Err(e) => println!("ERR {e}"),
    }
}
