fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let cat: darts::template::Category = std::env::args().nth(1).unwrap().parse().unwrap();
    let out = std::env::args().nth(2).unwrap();
    let options = darts::nets::DatasetOptions {
        category: cat,
        points: 8192,
        ..Default::default()
    };
    let t = std::time::Instant::now();
    let d = darts::nets::build_dataset(root, &options, None).unwrap();
    d.save(std::path::Path::new(&out)).unwrap();
    println!("{} frames in {:?}", d.len(), t.elapsed());
}
