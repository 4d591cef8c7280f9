//! Every "algorithms spec N.N" / "environments spec N.N" the code and docs cite names a section
//! of `docs/spec/algorithms.md` / `docs/spec/environments.md`, and no citation leaves out which
//! of the two it means.

use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The section numbers of a spec: "## 8. Title" gives "8", "### 8.3 Title" gives "8.3".
fn sections(doc: &str) -> Vec<String> {
    let text = std::fs::read_to_string(Path::new(ROOT).join("docs/spec").join(doc)).unwrap();
    text.lines()
        .filter_map(|l| {
            let rest = l.strip_prefix("### ").or_else(|| l.strip_prefix("## "))?;
            let num = rest.split_whitespace().next()?.trim_end_matches('.');
            num.chars()
                .all(|c| c.is_ascii_digit() || c == '.')
                .then(|| num.to_string())
        })
        .collect()
}

/// The files whose text may cite the spec (the spec and this test's examples excepted).
fn files() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                if !p.ends_with("docs/spec") {
                    walk(&p, out);
                }
            } else if matches!(p.extension().and_then(|e| e.to_str()), Some("rs" | "md" | "toml"))
                && !p.ends_with("tests/spec_citations.rs")
            {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    for d in ["src", "tests", "benches", "data", "docs"] {
        walk(&Path::new(ROOT).join(d), &mut out);
    }
    out.extend(["README.md", "results/README.md", "Makefile"].map(|f| Path::new(ROOT).join(f)));
    out
}

/// A file's text as one line, comment markers dropped, so a citation wrapped over two comment
/// lines reads as one.
fn flat(text: &str) -> String {
    text.lines()
        .map(|l| {
            let l = l.trim_start();
            ["//!", "///", "//", "#"]
                .iter()
                .find_map(|m| l.strip_prefix(m))
                .unwrap_or(l)
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Every citation in `text`: (document, the section numbers it names), and the bare citations
/// ("spec 8.3" without a document), each with the words around it.
fn citations(text: &str) -> (Vec<(&'static str, Vec<String>)>, Vec<String>) {
    let (mut found, mut bare) = (Vec::new(), Vec::new());
    for line in text.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        for (i, w) in words.iter().enumerate() {
            let w = w.trim_start_matches(['(', '`', '"']);
            // "spec 8.3", "specs 2.7", "spec section 8", "specs sections 1 and 6".
            let first = i + 1 + usize::from(words.get(i + 1).is_some_and(|n| matches!(*n, "section" | "sections")));
            let next = words.get(first).map(|n| n.trim_start_matches('('));
            if !matches!(w, "spec" | "specs") || !next.is_some_and(|n| n.starts_with(|c: char| c.is_ascii_digit())) {
                continue;
            }
            let doc = match i.checked_sub(1).map(|j| words[j].trim_start_matches(['(', '`', '"'])) {
                Some("algorithms") => "algorithms.md",
                Some("environments") => "environments.md",
                _ => {
                    bare.push(words[i.saturating_sub(6)..(i + 3).min(words.len())].join(" "));
                    continue;
                }
            };
            // "8.3", "2.6-2.8", "8.1, 8.2", "1 and 6": numbers until a word that is none.
            let mut nums = Vec::new();
            for n in &words[first..] {
                if *n == "and" {
                    continue;
                }
                let clean = n.trim_end_matches([',', ')', ';', ':', '.']);
                let parts: Vec<&str> = clean.split('-').collect();
                if parts.is_empty()
                    || !parts
                        .iter()
                        .all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_digit() || c == '.'))
                {
                    break;
                }
                nums.extend(parts.iter().map(|p| p.trim_end_matches('.').to_string()));
                if clean.len() != n.len() && !n.ends_with(',') {
                    break;
                }
            }
            found.push((doc, nums));
        }
    }
    (found, bare)
}

#[test]
fn every_spec_citation_names_a_section_that_exists() {
    let known = [
        ("algorithms.md", sections("algorithms.md")),
        ("environments.md", sections("environments.md")),
    ];
    assert!(
        known.iter().all(|(_, s)| s.len() > 20),
        "the spec documents have their sections"
    );
    let (mut missing, mut bare, mut count) = (Vec::new(), Vec::new(), 0);
    for f in files() {
        let text = std::fs::read_to_string(&f).unwrap();
        let (found, b) = citations(&flat(&text));
        bare.extend(b.into_iter().map(|l| format!("{}: {l}", f.display())));
        for (doc, nums) in found {
            let have = &known.iter().find(|(d, _)| *d == doc).unwrap().1;
            for n in nums {
                count += 1;
                if !have.contains(&n) {
                    missing.push(format!("{}: {doc} {n}", f.display()));
                }
            }
        }
    }
    assert!(count > 80, "only {count} citations found: the scan is broken");
    assert!(
        missing.is_empty(),
        "citations of sections that do not exist:\n{}",
        missing.join("\n")
    );
    assert!(
        bare.is_empty(),
        "citations that do not say which spec:\n{}",
        bare.join("\n")
    );
}

#[test]
fn the_citation_scanner_reads_lists_and_ranges_and_catches_bad_ones() {
    let (found, bare) = citations("x (algorithms spec 2.6-2.8, 6.3, 7). y environments spec 1 and 6; spec 4.1 here");
    assert_eq!(
        found,
        vec![
            (
                "algorithms.md",
                vec!["2.6".into(), "2.8".into(), "6.3".into(), "7".into()]
            ),
            ("environments.md", vec!["1".into(), "6".into()]),
        ]
    );
    assert_eq!(bare.len(), 1);
    // A citation wrapped over two comment lines is read whole.
    let (found, bare) = citations(&flat(
        "/// the values (algorithms\n/// spec 8.3) and the CODE's (specs\n/// section 1)",
    ));
    assert_eq!(found, vec![("algorithms.md", vec!["8.3".to_string()])]);
    assert_eq!(bare.len(), 1);
    let s = sections("algorithms.md");
    assert!(s.contains(&"8.3".to_string()) && s.contains(&"12".to_string()) && !s.contains(&"8.9".to_string()));
}
