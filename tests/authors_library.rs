//! y of the demo hierarchy as the authors' own C++ library computes it: `tpik::iCAT` of
//! GRAAL-Lab/tpik (commit 69a1232) with rml (cccbb9ef), built here with g++ 12 -O2 and run on
//! `tpik::demo` (λ = 1e-3, threshold = 1e-4 on every level, the least-priority level given
//! as real 13×13 identities, which the library's own `Solver` fails to build). The values
//! were printed to 10 significant digits; their library's code is not part of this project.

use tpik::core::{Params, Solver};
use tpik::demo::{DOF, Demo};

const APPROACH: [f64; 13] = [
    0.07216180552,
    0.2537117111,
    -0.1207944249,
    0.05332744194,
    0.15,
    -0.07292641498,
    0.1946563564,
    0.1889794921,
    -0.1932891391,
    -0.1489751476,
    -0.0742796031,
    -0.2902297666,
    0.1668008119,
];

const TRANSITIONAL: [f64; 13] = [
    0.1723399656,
    0.242129354,
    -0.002527828097,
    0.06167123645,
    -0.003727828513,
    -0.08844323737,
    0.01128177847,
    0.1697044281,
    -0.04803861534,
    -0.04475515433,
    0.01025654739,
    -0.1601339098,
    -0.02239772119,
];

#[test]
fn icat_reproduces_the_authors_library() {
    for (demo, want) in [
        (Demo::<f64>::new(), APPROACH),
        (Demo::<f64>::transitional(), TRANSITIONAL),
    ] {
        let mut s = Solver::<f64, DOF>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap());
        let y = demo.solve(&mut s).unwrap();
        let err: f64 = y
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        let norm: f64 = want.iter().map(|b| b * b).sum::<f64>().sqrt();
        // 10 printed digits: the comparison is limited by the print, about 1e-11 relative
        assert!(err < 1e-9 * norm, "{err:e}: {y:?}");
    }
}
