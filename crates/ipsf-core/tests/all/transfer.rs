//! `ipsf_core::transfer` against colour-science's IEC 61966-2-1 and gamma
//! implementations (values written by tools/transfer_golden.py).

use ipsf_core::transfer::Transfer;

#[test]
fn matches_colour_science_to_1e6() {
    let text = include_str!("../data/transfer_golden.csv");
    let mut n = 0;
    let mut worst = 0.0f64;
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let t: Transfer = f[0].parse().unwrap();
        let input: f64 = f[2].parse().unwrap();
        let want: f64 = f[3].parse().unwrap();
        let got = match f[1] {
            "decode" => t.decode(input),
            "encode" => t.encode(input),
            d => panic!("unknown direction {d}"),
        };
        let err = (got - want).abs();
        worst = worst.max(err);
        assert!(err <= 1e-6, "{line}: got {got}");
        n += 1;
    }
    assert!(n > 2000, "only {n} rows");
    // The formulas are the same; only rounding differs.
    assert!(worst < 1e-12, "worst difference {worst}");
}

#[test]
fn f32_image_round_trip() {
    use ipsf_core::Image;
    use ndarray::Array2;
    let p = Array2::from_shape_fn((4, 64), |(i, j)| (i * 64 + j) as f32 / 255.0);
    let mut img = Image::gray(p.clone());
    Transfer::Srgb.decode_image(&mut img);
    // sRGB decoding darkens mid tones.
    assert!(img.planes()[0][[1, 0]] < p[[1, 0]]);
    Transfer::Srgb.encode_image(&mut img);
    for (a, b) in img.planes()[0].iter().zip(p.iter()) {
        assert!((a - b).abs() < 1e-6, "{a} {b}");
    }
}
