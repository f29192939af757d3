//! Fuzzing the URDF reader: the reference robots, mutated (bytes cut, tokens inserted,
//! numbers replaced by extreme or non-finite ones, sections duplicated), are either
//! refused with an error or give a model whose algorithms run — never a panic, never a
//! hang (each case is timed).

use std::time::{Duration, Instant};

use proptest::prelude::*;
use spacemanip_model::multibody::{self, Data, Model, RootJoint};

const FILES: [&str; 4] = [
    include_str!("data/robots/freeflyer_arm3.urdf"),
    include_str!("data/robots/paper_planar.urdf"),
    include_str!("data/robots/tree_mixed.urdf"),
    include_str!("data/robots/two_arm_hub.urdf"),
];

const TOKENS: [&str; 24] = [
    "<",
    ">",
    "\"",
    "/>",
    "</link>",
    "</joint>",
    "<link name=\"extra\"/>",
    "<joint name=\"jx\" type=\"fixed\"><parent link=\"base\"/><child link=\"extra\"/></joint>",
    "<joint name=\"jy\" type=\"revolute\"><parent link=\"ee\"/><child link=\"base\"/></joint>",
    "nan",
    "inf",
    "-1e308",
    "1e309",
    "0",
    "-0",
    "1e-320",
    "<!DOCTYPE r>",
    "&amp;",
    "&x;",
    "<![CDATA[",
    "<!--",
    "<mimic joint=\"a\"/>",
    "type=\"floating\"",
    "\u{0}",
];

#[derive(Debug, Clone)]
enum Mutation {
    Cut { at: usize, len: usize },
    Insert { at: usize, token: usize },
    Number { nth: usize, value: f64 },
    Duplicate { at: usize, len: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 0usize..64).prop_map(|(at, len)| Mutation::Cut { at, len }),
        (any::<usize>(), 0usize..TOKENS.len())
            .prop_map(|(at, token)| Mutation::Insert { at, token }),
        (
            any::<usize>(),
            prop_oneof![
                Just(f64::NAN),
                Just(f64::INFINITY),
                Just(-1e308),
                Just(1e300),
                Just(0.0),
                Just(-1.0),
                -1e3f64..1e3
            ]
        )
            .prop_map(|(nth, value)| Mutation::Number { nth, value }),
        (any::<usize>(), 1usize..400).prop_map(|(at, len)| Mutation::Duplicate { at, len }),
    ]
}

fn char_floor(s: &str, i: usize) -> usize {
    let mut i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(text: &mut String, m: &Mutation) {
    let n = text.len().max(1);
    match *m {
        Mutation::Cut { at, len } => {
            let a = char_floor(text, at % n);
            let b = char_floor(text, a + len);
            text.replace_range(a..b, "");
        }
        Mutation::Insert { at, token } => {
            let a = char_floor(text, at % n);
            text.insert_str(a, TOKENS[token]);
        }
        Mutation::Number { nth, value } => {
            // Replace the nth number-looking token inside quotes.
            let spans: Vec<(usize, usize)> = text
                .match_indices(|c: char| c.is_ascii_digit())
                .map(|(i, _)| i)
                .fold(Vec::new(), |mut v: Vec<(usize, usize)>, i| {
                    match v.last_mut() {
                        Some(last) if last.1 == i => last.1 = i + 1,
                        _ => v.push((i, i + 1)),
                    }
                    v
                });
            if !spans.is_empty() {
                let (a, b) = spans[nth % spans.len()];
                text.replace_range(a..b, &format!("{value:e}"));
            }
        }
        Mutation::Duplicate { at, len } => {
            let a = char_floor(text, at % n);
            let b = char_floor(text, a + len);
            let piece = text[a..b].to_string();
            text.insert_str(b, &piece);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn mutated_urdfs_never_panic_nor_hang(
        file in 0usize..FILES.len(),
        mutations in proptest::collection::vec(mutation(), 1..6),
        root in 0usize..3,
    ) {
        let mut text = FILES[file].to_string();
        for m in &mutations {
            apply(&mut text, m);
        }
        let root = [RootJoint::FreeFlyer, RootJoint::Planar, RootJoint::Fixed][root];
        let t0 = Instant::now();
        match Model::from_urdf_str(&text, root) {
            Err(e) => {
                // A message, not a panic.
                prop_assert!(!e.to_string().is_empty());
            }
            Ok(model) => {
                let mut data = Data::new(&model);
                let q = model.neutral();
                let v = vec![0.1; model.nv()];
                multibody::crba(&model, &mut data, q.as_slice());
                multibody::aba(&model, &mut data, q.as_slice(), &v, &v);
                multibody::nle(&model, &mut data, q.as_slice(), &v);
                for f in 0..model.frames().len() {
                    multibody::frame_jacobian(&model, &mut data, f);
                }
            }
        }
        prop_assert!(t0.elapsed() < Duration::from_secs(2), "took {:?}", t0.elapsed());
    }
}
