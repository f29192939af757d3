//! The scenario loader never panics: random TOML documents (known keys with values of
//! their type or of any other, random keys and tables, values including `nan`, `inf`, huge,
//! negative and subnormal numbers, ragged arrays and matrices), byte-level mutations of the
//! reference scenario and random `--set` arguments go through `Scenario::from_text`; every
//! error names the file or the `--set` argument, and every accepted scenario builds.

use std::path::Path;

use proptest::prelude::*;
use spacemanip::config::Scenario;

/// The type a known key expects.
#[derive(Debug, Clone, Copy)]
enum Ty {
    Num,
    Arr(usize),
    Mat(usize, usize),
    Word(&'static [&'static str]),
    Bool,
    Int,
    Text,
}

const THRUSTERS: &[&str] = &["clip-and-double", "bidirectional"];
const KINDS: &[&str] = &["tsm", "transpose-pd", "computed-torque"];
const LAWS: &[&str] = &["boundary-layer", "sign"];
const FORCES: &[&str] = &["brownian", "constant", "replay"];
const INCREMENTS: &[&str] = &["paper", "wiener", "scaled-wiener"];
const METHODS: &[&str] = &["rk4", "rosenbrock", "dopri5"];
const POLICIES: &[&str] = &["error", "warn", "ignore"];

/// The known tables, their keys and types (docs/scenario.md).
const KEYS: &[(&str, &[(&str, Ty)])] = &[
    ("", &[("name", Ty::Text), ("seed", Ty::Int)]),
    (
        "plant",
        &[
            ("mount", Ty::Arr(2)),
            ("l", Ty::Arr(3)),
            ("lc", Ty::Arr(3)),
            ("m0", Ty::Num),
            ("i0", Ty::Num),
            ("m", Ty::Arr(3)),
            ("i", Ty::Arr(3)),
            ("thruster_arm", Ty::Num),
            ("thrusters", Ty::Word(THRUSTERS)),
        ],
    ),
    (
        "controller",
        &[
            ("kind", Ty::Word(KINDS)),
            ("law", Ty::Word(LAWS)),
            ("omega0", Ty::Num),
            ("omega1", Ty::Num),
            ("alpha1", Ty::Num),
            ("eps", Ty::Num),
            ("c_prime", Ty::Num),
            ("c0", Ty::Num),
            ("a", Ty::Num),
            ("b1", Ty::Num),
            ("b2", Ty::Num),
            ("w1", Ty::Num),
            ("w2", Ty::Num),
            ("f_bound", Ty::Num),
            ("kp", Ty::Num),
            ("kd", Ty::Num),
        ],
    ),
    (
        "uncertainty",
        &[
            ("sigma", Ty::Num),
            ("dJ", Ty::Mat(6, 6)),
            ("dB", Ty::Mat(6, 11)),
        ],
    ),
    (
        "disturbance",
        &[
            ("kind", Ty::Word(FORCES)),
            ("increment", Ty::Word(INCREMENTS)),
            ("mean", Ty::Arr(2)),
            ("h_f", Ty::Num),
            ("f0", Ty::Arr(2)),
            ("file", Ty::Text),
        ],
    ),
    (
        "trajectory",
        &[
            ("x_e0", Ty::Num),
            ("y_e0", Ty::Num),
            ("phi3", Ty::Num),
            ("speed", Ty::Num),
            ("amp", Ty::Num),
            ("chirp", Ty::Num),
        ],
    ),
    (
        "initial",
        &[("q", Ty::Arr(6)), ("qd", Ty::Arr(6)), ("q_sigma", Ty::Num)],
    ),
    (
        "integrator",
        &[
            ("method", Ty::Word(METHODS)),
            ("t_end", Ty::Num),
            ("dt", Ty::Num),
            ("control_dt", Ty::Num),
            ("rtol", Ty::Num),
            ("atol", Ty::Num),
            ("h_max", Ty::Num),
            ("jacobian_reuse", Ty::Int),
            ("on_unstable", Ty::Word(POLICIES)),
            ("guard_interval", Ty::Num),
        ],
    ),
    (
        "output",
        &[
            ("dir", Ty::Text),
            ("record_interval", Ty::Num),
            ("figures", Ty::Bool),
        ],
    ),
];

/// Enum spellings and other strings worth trying.
const WORDS: &[&str] = &[
    "tsm",
    "transpose-pd",
    "computed-torque",
    "boundary-layer",
    "sign",
    "brownian",
    "constant",
    "replay",
    "paper",
    "wiener",
    "scaled-wiener",
    "clip-and-double",
    "bidirectional",
    "rk4",
    "rosenbrock",
    "dopri5",
    "error",
    "warn",
    "ignore",
    "",
    "../x",
    ".hidden",
    "no_such.csv",
    "a\\u0000b",
    "é",
];

/// A TOML number or special value, as text.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        30 => prop::sample::select(vec![
            "nan", "+inf", "-inf", "-nan", "0", "-0.0", "1e308", "1.7976931348623157e308",
            "5e-324", "1e-300", "9223372036854775807", "-9223372036854775808",
            "0x7fffffffffffffff", "0.6", "25.0", "1e-3",
        ])
        .prop_map(String::from),
        20 => (-3i64..40).prop_map(|k| k.to_string()),
        5 => any::<i64>().prop_map(|k| k.to_string()),
        10 => any::<f64>().prop_map(|x| format!("{x:?}").replace("NaN", "nan")),
        20 => (-1e3f64..1e3).prop_map(|x| format!("{x:e}")),
        20 => (0.0f64..1.0).prop_map(|x| format!("{x}")),
    ]
}

/// A scalar TOML value, as text.
fn scalar() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => number(),
        1 => any::<bool>().prop_map(|b| b.to_string()),
        2 => prop::sample::select(WORDS).prop_map(|w| format!("\"{w}\"")),
        1 => "[a-zA-Z0-9 _.=\\[\\]-]{0,8}".prop_map(|s| format!("{s:?}")),
        1 => Just("1979-05-27T07:32:00Z".to_string()),

    ]
}

/// Any TOML value: scalars, arrays (ragged, nested, mixed) and inline tables.
fn value() -> impl Strategy<Value = String> {
    scalar().prop_recursive(3, 64, 12, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..12).prop_map(|v| format!("[{}]", v.join(", "))),
            prop::collection::vec(prop::collection::vec(number(), 5..12), 4..8).prop_map(|m| {
                let rows: Vec<String> = m.iter().map(|r| format!("[{}]", r.join(", "))).collect();
                format!("[\n  {},\n]", rows.join(",\n  "))
            }),
            prop::collection::btree_map("[a-z]{1,4}", inner, 0..4).prop_map(|kv| {
                let kv: Vec<String> = kv.iter().map(|(k, v)| format!("{k} = {v}")).collect();
                format!("{{ {} }}", kv.join(", "))
            }),
        ]
    })
}

/// A value of type `ty`: mostly of the right shape (any number, `nan` and `inf` included),
/// sometimes of a wrong length, raggedness or type.
fn typed(ty: Ty) -> BoxedStrategy<String> {
    let right = match ty {
        Ty::Num => number().boxed(),
        Ty::Arr(n) => prop_oneof![
            6 => prop::collection::vec(number(), n..=n),
            1 => prop::collection::vec(number(), n.saturating_sub(1)..=n + 1),
        ]
        .prop_map(|v| format!("[{}]", v.join(", ")))
        .boxed(),
        Ty::Mat(r, c) => prop_oneof![
            6 => prop::collection::vec(prop::collection::vec(number(), c..=c), r..=r),
            1 => prop::collection::vec(prop::collection::vec(number(), c - 1..=c + 1), r - 1..=r + 1),
        ]
        .prop_map(|m| {
            let rows: Vec<String> = m.iter().map(|r| format!("[{}]", r.join(", "))).collect();
            format!("[\n  {},\n]", rows.join(",\n  "))
        })
        .boxed(),
        Ty::Word(words) => prop_oneof![
            8 => prop::sample::select(words),
            1 => prop::sample::select(WORDS),
        ]
        .prop_map(|w| format!("\"{w}\""))
        .boxed(),
        Ty::Bool => any::<bool>().prop_map(|b| b.to_string()).boxed(),
        Ty::Int => prop_oneof![
            4 => (0i64..20).prop_map(|k| k.to_string()),
            1 => any::<i64>().prop_map(|k| k.to_string()),
        ]
        .boxed(),
        Ty::Text => prop_oneof![
            3 => "[a-z]{1,8}".prop_map(|w| format!("{w:?}")),
            1 => prop::sample::select(WORDS).prop_map(|w| format!("\"{w}\"")),
        ]
        .boxed(),
    };
    prop_oneof![8 => right, 1 => value()].boxed()
}

/// A known key of `table` with a value, or a random key with any value.
fn entry(table: &'static str) -> BoxedStrategy<(String, String)> {
    let known: Vec<(&'static str, Ty)> = KEYS
        .iter()
        .find(|(t, _)| *t == table)
        .map(|(_, ks)| ks.to_vec())
        .unwrap_or_default();
    let random = (
        prop_oneof!["x_[a-z_]{1,6}", "\"y[a-z. \\[\\]]{0,6}\""],
        value(),
    );
    if known.is_empty() {
        return random.boxed();
    }
    prop_oneof![
        12 => prop::sample::select(known)
            .prop_flat_map(|(k, ty)| (Just(k.to_string()), typed(ty))),
        1 => random,
    ]
    .boxed()
}

/// `key = value` lines, each key at most once (a repeated key is a syntax error, which the
/// mutation test covers), so that most documents reach the type and range checks.
fn body(table: &'static str) -> impl Strategy<Value = String> {
    prop::collection::vec(entry(table), 0..8).prop_map(|kv| {
        let mut seen = std::collections::BTreeSet::new();
        kv.iter()
            .filter(|(k, _)| seen.insert(k.clone()))
            .map(|(k, v)| format!("{k} = {v}\n"))
            .collect::<String>()
    })
}

/// One table: a (mostly) known header, once, and its body.
fn table(name: &'static str) -> impl Strategy<Value = String> {
    (0..40u8, "[a-z]{1,6}", body(name)).prop_map(move |(kind, random, body)| {
        let header = match kind {
            0 => format!("[z{random}]"),
            1 => format!("[[{name}]]"),
            2 => format!("[{name}.{random}]"),
            _ => format!("[{name}]   # comment"),
        };
        format!("{header}\n{body}")
    })
}

/// A document: top-level keys, then some of the tables in any order.
fn document() -> impl Strategy<Value = String> {
    let tables: Vec<&'static str> = KEYS
        .iter()
        .map(|(t, _)| *t)
        .filter(|t| !t.is_empty())
        .collect();
    (
        body(""),
        prop::sample::subsequence(tables, 0..=8)
            .prop_shuffle()
            .prop_flat_map(|ts| ts.into_iter().map(table).collect::<Vec<_>>()),
    )
        .prop_map(|(top, tables)| top + &tables.concat())
}

/// A `--set` argument: a known dotted key and a value, or garbage.
fn set_arg() -> impl Strategy<Value = String> {
    let tables: Vec<&'static str> = KEYS.iter().map(|(t, _)| *t).collect();
    prop_oneof![
        6 => prop::sample::select(tables).prop_flat_map(|t| {
            entry(t).prop_map(move |(k, v)| {
                let k = if t.is_empty() { k } else { format!("{t}.{k}") };
                format!("{k}={}", v.replace('\n', " "))
            })
        }),
        1 => "[a-z.=\\[\\] ]{0,12}",
    ]
}

/// Loads `text` with `overrides` and checks what must hold whatever the input.
fn check(text: &str, overrides: &[String]) -> Result<(), TestCaseError> {
    let path = Path::new("fuzz-dir/fuzz.toml");
    match Scenario::from_text(text, path, overrides) {
        Ok(sc) => {
            // Accepted scenarios build (the builder `expect`s validated values); skip only
            // the ones that would draw millions of force cells.
            let g = &sc.integrator;
            if g.t_end / sc.disturbance.h_f < 1e5 {
                sc.build(Path::new("fuzz-dir"), 0)
                    .map_err(|e| TestCaseError::fail(format!("accepted but not built: {e}")))?;
            }
        }
        Err(e) => {
            let msg = e.to_string();
            prop_assert!(
                msg.contains("fuzz.toml") || msg.starts_with("--set "),
                "error names neither the file nor the argument: {msg}"
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1024, ..ProptestConfig::default() })]

    #[test]
    fn random_documents_never_panic(doc in document(), sets in prop::collection::vec(set_arg(), 0..3)) {
        check(&doc, &sets)?;
    }

    #[test]
    fn mutated_reference_scenario_never_panics(
        edits in prop::collection::vec((any::<prop::sample::Index>(), 0..4u8, "[\\[\\]=\"\\n#.a-z0-9 -]{0,3}"), 1..6),
    ) {
        let mut text = std::fs::read_to_string(crate::common::config("paper.toml")).unwrap();
        for (at, op, ins) in edits {
            let mut k = at.index(text.len() + 1);
            while !text.is_char_boundary(k) {
                k -= 1;
            }
            match op {
                0 => {
                    let mut end = (k + ins.len().max(1)).min(text.len());
                    while !text.is_char_boundary(end) {
                        end += 1;
                    }
                    text.replace_range(k..end, "");
                }
                _ => text.insert_str(k, &ins),
            }
        }
        check(&text, &[])?;
    }
}

#[test]
fn deeply_nested_arrays_are_an_error_not_a_crash() {
    for depth in [64, 1000, 100_000] {
        let text = format!(
            "[initial]\nq = {}{}\n",
            "[".repeat(depth),
            "]".repeat(depth)
        );
        let err = Scenario::from_text(&text, Path::new("deep.toml"), &[]).unwrap_err();
        assert!(err.to_string().contains("deep.toml"), "{err}");
    }
}
