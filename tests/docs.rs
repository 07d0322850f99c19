//! The docs' drift check: every command shown in README.md,
//! ARCHITECTURE.md and docs/**/*.md, in code blocks (fenced or indented)
//! and in inline code spans, is checked against the binary and the tree. For `asperity …`,
//! `cargo run … -- …` and `scripts/*.sh …`: the subcommand exists, every
//! `--flag` (and short `-o`) is one that `asperity <sub> --help` lists,
//! every `scripts/` path exists, a `cargo run --example NAME` names an
//! example, and every repo-relative path a command names (one whose first
//! component is in the tree, outputs excepted) exists. The checker's own
//! tests plant a wrong flag, subcommand, path, script and example and
//! expect each refused. docs/cli.md's table holds every flag of every
//! command. The README's technique table is the output of `asperity
//! techniques`, its library example is the crate's doctest, it links every
//! topic file, and it stays a front page (at most 250 lines).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

const BIN: &str = env!("CARGO_BIN_EXE_asperity");
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The topic files issue 38 names; each must exist.
const TOPICS: [&str; 9] = [
    "building",
    "cli",
    "scenes",
    "embedding",
    "viewer",
    "bench",
    "limits",
    "techniques",
    "timing",
];

/// Flags that take the next token as an output path (not checked for
/// existence: a command may create it).
const OUTPUT_FLAGS: [&str; 5] = ["-o", "--output", "--out", "--images", "--gbuffer"];

/// README.md, ARCHITECTURE.md and every Markdown file under docs/, sorted.
fn docs() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).expect("docs/ is a folder") {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "md") {
                out.push(path);
            }
        }
    }
    let root = Path::new(ROOT);
    let mut out = vec![root.join("README.md"), root.join("ARCHITECTURE.md")];
    walk(&root.join("docs"), &mut out);
    out.sort();
    out
}

/// One command line found in a doc, with where it was found.
#[derive(Debug)]
struct Shown {
    line: usize,
    text: String,
    /// From an inline code span (a synopsis: `[--flag N]`, placeholders),
    /// not a code block (a line to run as written).
    inline: bool,
}

/// Whether a line (after any `NAME=value` prefixes) is a command this
/// check reads.
fn is_command(line: &str) -> bool {
    let mut rest = line.trim_start();
    while let Some((word, tail)) = rest.split_once(' ') {
        if is_assignment(word) {
            rest = tail.trim_start();
        } else {
            break;
        }
    }
    let first = rest.split(' ').next().unwrap_or("");
    rest.starts_with("asperity ")
        || rest.starts_with("cargo run ")
        || (first.trim_start_matches("./").starts_with("scripts/") && first.ends_with(".sh"))
}

fn is_assignment(word: &str) -> bool {
    word.split_once('=').is_some_and(|(name, _)| {
        !name.is_empty()
            && name
                .chars()
                .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
    })
}

/// Every command in a Markdown text: the lines of fenced and indented code
/// blocks (continuations joined) and the inline code spans outside them.
fn extract(md: &str) -> Vec<Shown> {
    let mut shown = Vec::new();
    let mut prose = String::new();
    let mut fence = false;
    let mut shell_fence = false;
    let mut pending: Option<(usize, String)> = None;
    let mut prev_blank = true;
    let mut in_indented = false;
    for (i, raw) in md.lines().enumerate() {
        let n = i + 1;
        let trimmed = raw.trim_start();
        if let Some(info) = trimmed.strip_prefix("```") {
            // A fence opens a block of commands only for a shell (or no)
            // language: a TOML `asperity = { ... }` line is not one.
            shell_fence = fence || matches!(info.trim(), "" | "sh" | "bash" | "shell" | "console");
            fence = !fence;
            prose.push('\n');
            prev_blank = false;
            continue;
        }
        if fence && !shell_fence {
            prose.push('\n');
            continue;
        }
        let indented = !fence && raw.starts_with("    ") && (prev_blank || in_indented);
        in_indented = indented;
        prev_blank = raw.trim().is_empty();
        if !(fence || indented) {
            prose.push_str(raw);
            prose.push('\n');
            continue;
        }
        prose.push('\n');
        let code = raw.trim();
        let (start, mut text) = match pending.take() {
            Some((start, text)) => (start, text + " " + code),
            None if is_command(code) => (n, code.to_string()),
            None => continue,
        };
        if text.ends_with('\\') {
            text.pop();
            pending = Some((start, text));
        } else {
            shown.push(Shown {
                line: start,
                text,
                inline: false,
            });
        }
    }
    // Inline spans, possibly wrapped over lines; `\|` is a table's escape.
    let mut line = 1;
    let mut parts = prose.split('`');
    while let Some(outside) = parts.next() {
        line += outside.matches('\n').count();
        let Some(span) = parts.next() else { break };
        let text = span.replace('\n', " ").replace("\\|", "|");
        if is_command(&text) {
            shown.push(Shown {
                line,
                text,
                inline: true,
            });
        }
        line += span.matches('\n').count();
    }
    shown
}

/// Ends the word being read: pushed onto the last command unless it is a
/// redirection's target.
fn end_word(word: &mut String, in_word: &mut bool, cmds: &mut [Vec<String>], skip: &mut bool) {
    if *in_word {
        if *skip {
            *skip = false;
        } else if let Some(last) = cmds.last_mut() {
            last.push(std::mem::take(word));
        }
        word.clear();
        *in_word = false;
    }
}

/// A shell line split into simple commands of words: quotes and
/// backslashes as the shell reads them, `#` comments dropped, split at
/// `&&`, `||`, `|`, `;` and `&`; a redirection and its target dropped.
fn shell_words(line: &str) -> Vec<Vec<String>> {
    let mut commands = vec![Vec::new()];
    let mut word = String::new();
    let mut in_word = false;
    let mut chars = line.chars().peekable();
    let mut skip_next = false;
    while let Some(c) = chars.next() {
        match c {
            '\'' => {
                in_word = true;
                for q in chars.by_ref() {
                    if q == '\'' {
                        break;
                    }
                    word.push(q);
                }
            }
            '"' => {
                in_word = true;
                while let Some(q) = chars.next() {
                    match q {
                        '"' => break,
                        '\\' => word.extend(chars.next()),
                        _ => word.push(q),
                    }
                }
            }
            '\\' => {
                in_word = true;
                word.extend(chars.next());
            }
            '#' if !in_word => break,
            ' ' | '\t' => end_word(&mut word, &mut in_word, &mut commands, &mut skip_next),
            '&' | '|' | ';' => {
                end_word(&mut word, &mut in_word, &mut commands, &mut skip_next);
                if chars.peek() == Some(&c) {
                    chars.next();
                }
                commands.push(Vec::new());
            }
            '>' | '<' => {
                end_word(&mut word, &mut in_word, &mut commands, &mut skip_next);
                if chars.peek() == Some(&c) {
                    chars.next();
                }
                skip_next = true;
            }
            _ => {
                in_word = true;
                word.push(c);
            }
        }
    }
    end_word(&mut word, &mut in_word, &mut commands, &mut skip_next);
    commands.retain(|c| !c.is_empty());
    commands
}

/// What `asperity [SUB [SUBSUB]] --help` lists: its subcommands and its
/// flags (long and short), memoised per process.
#[derive(Clone, Debug, Default)]
struct Help {
    commands: Vec<String>,
    flags: Vec<String>,
    /// Each option's spellings (`["-o", "--output"]`).
    options: Vec<Vec<String>>,
}

fn help(path: &[&str]) -> Result<Help, String> {
    static CACHE: Mutex<Option<HashMap<String, Help>>> = Mutex::new(None);
    let key = path.join(" ");
    if let Some(h) = CACHE
        .lock()
        .unwrap()
        .get_or_insert_with(HashMap::new)
        .get(&key)
    {
        return Ok(h.clone());
    }
    let out = Command::new(BIN)
        .args(path)
        .arg("--help")
        .output()
        .expect("the binary runs");
    if !out.status.success() {
        return Err(format!(
            "`asperity {key} --help` failed: {}",
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .next()
                .unwrap_or("")
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut h = Help::default();
    let mut section = "";
    for line in text.lines() {
        if !line.starts_with(' ') {
            section = line.trim_end_matches(':');
            continue;
        }
        let item = line.trim_start();
        match section {
            "Commands" => {
                if let Some(name) = item.split_whitespace().next() {
                    h.commands.push(name.to_string());
                }
            }
            "Options" => {
                // "-o, --output <OUTPUT>", "--json", "-h, --help"
                let spec = item.split("  ").next().unwrap_or("");
                let names: Vec<String> = spec
                    .split([',', ' '])
                    .filter(|p| p.starts_with('-'))
                    .map(str::to_string)
                    .collect();
                h.flags.extend(names.iter().cloned());
                if !names.is_empty() {
                    h.options.push(names);
                }
            }
            _ => {}
        }
    }
    CACHE
        .lock()
        .unwrap()
        .get_or_insert_with(HashMap::new)
        .insert(key, h.clone());
    Ok(h)
}

/// The repository's top-level entries: a token whose first component is
/// one of them is a repo-relative path.
fn is_repo_path(token: &str) -> bool {
    if token.starts_with(['/', '$', '~', '-']) || token.contains('=') || !token.contains('/') {
        return false;
    }
    let first = token.split('/').next().unwrap_or("");
    !first.is_empty() && first != "out" && first != "target" && Path::new(ROOT).join(first).exists()
}

fn check_paths(words: &[String], inline: bool) -> Result<(), String> {
    let mut output_next = false;
    for w in words {
        let is_output = std::mem::replace(&mut output_next, OUTPUT_FLAGS.contains(&w.as_str()));
        let token = w.trim_matches(|c| matches!(c, '[' | ']' | '(' | ')' | ','));
        if is_output
            || !is_repo_path(token)
            || (inline && token.chars().any(|c| c.is_ascii_uppercase()))
        {
            continue;
        }
        if !Path::new(ROOT).join(token).exists() {
            return Err(format!("`{token}` does not exist"));
        }
    }
    Ok(())
}

/// Checks `asperity`'s arguments: global flags, the subcommand (and a
/// `vdm`/`cache` subcommand), every flag against its `--help`.
fn check_asperity(args: &[String], inline: bool) -> Result<(), String> {
    let top = help(&[])?;
    let mut i = 0;
    while i < args.len() && args[i].starts_with('-') {
        let flag = args[i].split('=').next().unwrap();
        if !top.flags.iter().any(|f| f == flag) {
            return Err(format!("`asperity` has no global flag `{flag}`"));
        }
        i += if flag == "--adapter" && !args[i].contains('=') {
            2
        } else {
            1
        };
    }
    let Some(sub) = args.get(i) else {
        return Err("no subcommand".into());
    };
    if !top.commands.iter().any(|c| c == sub) {
        return Err(format!(
            "`asperity` has no subcommand `{sub}` (it has {:?})",
            top.commands
        ));
    }
    let mut path = vec![sub.as_str()];
    let mut h = help(&path)?;
    i += 1;
    if !h.commands.is_empty() {
        let Some(subsub) = args.get(i) else {
            // Prose may name the group (`asperity cache`); a line to run may not.
            return if inline {
                Ok(())
            } else {
                Err(format!("`asperity {sub}` needs a subcommand"))
            };
        };
        if !h.commands.iter().any(|c| c == subsub) {
            return Err(format!(
                "`asperity {sub}` has no subcommand `{subsub}` (it has {:?})",
                h.commands
            ));
        }
        path.push(subsub);
        h = help(&path)?;
        i += 1;
    }
    let cmd = path.join(" ");
    for arg in &args[i..] {
        let arg = arg.trim_start_matches('[');
        let flag = arg.split(['=', ']', '|']).next().unwrap();
        let is_flag = flag.starts_with("--")
            || (flag.len() == 2
                && flag.starts_with('-')
                && flag.as_bytes()[1].is_ascii_alphabetic());
        if is_flag
            && flag != "--"
            && !h.flags.iter().any(|f| f == flag)
            && !top.flags.iter().any(|f| f == flag)
        {
            return Err(format!(
                "`asperity {cmd}` has no flag `{flag}` (its --help lists {:?})",
                h.flags
            ));
        }
    }
    check_paths(&args[i..], inline)
}

/// Checks one shown command line; an error says what is wrong.
fn check(shown: &Shown) -> Result<(), String> {
    for mut words in shell_words(&shown.text) {
        while words.first().is_some_and(|w| is_assignment(w)) {
            words.remove(0);
        }
        let Some(first) = words.first().cloned() else {
            continue;
        };
        let script = first.trim_start_matches("./");
        if first == "asperity" {
            check_asperity(&words[1..], shown.inline)?;
        } else if first == "cargo" && words.get(1).is_some_and(|w| w == "run") {
            let dash = words.iter().position(|w| w == "--");
            let (opts, rest) = match dash {
                Some(d) => (&words[2..d], &words[d + 1..]),
                None => (&words[2..], &words[words.len()..]),
            };
            let manifest = opts
                .iter()
                .position(|w| w == "--manifest-path")
                .map(|m| opts.get(m + 1).ok_or("`--manifest-path` without a path"))
                .transpose()?
                .filter(|m| m.as_str() != "Cargo.toml");
            if let Some(manifest) = manifest {
                // Another package (examples/host-engine): its manifest
                // exists and each flag is one its src/main.rs parses.
                let dir = Path::new(ROOT)
                    .join(manifest)
                    .parent()
                    .map(Path::to_path_buf)
                    .ok_or("`--manifest-path` names no folder")?;
                if !Path::new(ROOT).join(manifest).is_file() {
                    return Err(format!("`{manifest}` does not exist"));
                }
                let main = std::fs::read_to_string(dir.join("src/main.rs"))
                    .map_err(|e| format!("{}: {e}", dir.join("src/main.rs").display()))?;
                for flag in rest.iter().filter(|w| w.starts_with("--")) {
                    let flag = flag.split('=').next().unwrap_or(flag);
                    if !main.contains(&format!("\"{flag}\"")) {
                        return Err(format!("`{manifest}`'s program parses no flag `{flag}`"));
                    }
                }
                check_paths(rest, shown.inline)?;
                continue;
            }
            match opts.iter().position(|w| w == "--example") {
                Some(e) => {
                    let name = opts.get(e + 1).ok_or("`--example` without a name")?;
                    let examples = Path::new(ROOT).join("examples");
                    if !examples.join(format!("{name}.rs")).is_file()
                        && !examples.join(name).is_dir()
                    {
                        return Err(format!("no example `{name}` under examples/"));
                    }
                    check_paths(rest, shown.inline)?;
                }
                None => check_asperity(rest, shown.inline)?,
            }
        } else if script.starts_with("scripts/") {
            if !Path::new(ROOT).join(script).is_file() {
                return Err(format!("`{script}` does not exist"));
            }
            check_paths(&words[1..], shown.inline)?;
        } else {
            // Other tools on the line (Xvfb, printf, sed, python3): their
            // repo paths only.
            check_paths(&words[1..], shown.inline)?;
        }
    }
    Ok(())
}

/// Every problem in one Markdown text, as `NAME:LINE: command: error`, and
/// how many commands were checked.
fn check_doc(name: &str, md: &str) -> (Vec<String>, usize) {
    let shown = extract(md);
    let errors = shown
        .iter()
        .filter_map(|s| {
            check(s)
                .err()
                .map(|e| format!("{name}:{}: `{}`: {e}", s.line, s.text))
        })
        .collect();
    (errors, shown.len())
}

#[test]
fn every_command_in_the_docs_exists_with_its_flags_and_paths() {
    let mut errors = Vec::new();
    let mut counts = Vec::new();
    for path in docs() {
        let name = path.strip_prefix(ROOT).unwrap().display().to_string();
        let (e, n) = check_doc(&name, &std::fs::read_to_string(&path).unwrap());
        errors.extend(e);
        counts.push((name, n));
    }
    assert!(
        errors.is_empty(),
        "{} drifted commands:\n{}",
        errors.len(),
        errors.join("\n")
    );
    let count = |n: &str| counts.iter().find(|(name, _)| name == n).map_or(0, |c| c.1);
    // The check reads the docs it is meant to: the README's two quick-start
    // scripts and its gallery line, the command table, the glTF commands.
    assert!(count("README.md") >= 3, "{counts:?}");
    assert!(count("docs/cli.md") >= 15, "{counts:?}");
    assert!(count("docs/scenes.md") >= 2, "{counts:?}");
    let total: usize = counts.iter().map(|c| c.1).sum();
    assert!(total >= 60, "only {total} commands found: {counts:?}");
}

#[test]
fn the_checker_refuses_planted_drift() {
    let doc = |cmd: &str| format!("Text.\n\n```sh\n{cmd}\n```\n");
    let good =
        "asperity render assets/scenes/bricks-plane.toml --technique pom --frames 5 -o out/x.png";
    let (errors, n) = check_doc("good", &doc(good));
    assert_eq!((errors.len(), n), (0, 1), "{errors:?}");
    for (planted, says) in [
        (
            "asperity render assets/scenes/bricks-plane.toml --timed 5 -o out/x.png",
            "no flag `--timed`",
        ),
        (
            "asperity paint assets/scenes/bricks-plane.toml",
            "no subcommand `paint`",
        ),
        (
            "asperity vdm bake --scene assets/scenes/terrain.toml",
            "no subcommand `bake`",
        ),
        (
            "asperity render assets/scenes/nowhere.toml -o out/x.png",
            "`assets/scenes/nowhere.toml` does not exist",
        ),
        (
            "LP_NUM_THREADS=2 scripts/nowhere.sh --quick",
            "`scripts/nowhere.sh` does not exist",
        ),
        (
            "cargo run --release --example nowhere -- 512",
            "no example `nowhere`",
        ),
        (
            "cargo run --release --manifest-path examples/host-engine/Cargo.toml -- --timed",
            "parses no flag `--timed`",
        ),
        (
            "cargo run --release -- --validation view assets/scenes/bricks-plane.toml --fps 60",
            "no flag `--fps`",
        ),
        ("asperity --verbose info", "no global flag `--verbose`"),
    ] {
        let (errors, _) = check_doc("planted", &doc(planted));
        assert_eq!(errors.len(), 1, "{planted}: {errors:?}");
        assert!(errors[0].contains(says), "{planted}: {}", errors[0]);
    }
    // Indented blocks, continuations and inline synopses are read too.
    let (errors, n) = check_doc(
        "forms",
        "Prose.\n\n    asperity accuracy assets/scenes/bricks-plane.toml \\\n      --timed 3 --jsn\n\nAnd `asperity bench SWEEP.toml -o DIR [--quik]`.\n",
    );
    assert_eq!(n, 2, "{errors:?}");
    assert!(errors[0].contains("no flag `--jsn`"), "{errors:?}");
    assert!(errors[1].contains("no flag `--quik`"), "{errors:?}");
}

#[test]
fn shell_words_reads_quotes_operators_and_comments() {
    assert_eq!(
        shell_words(r#"A=1 asperity render x.toml --set technique='"pom"' -o out/a.png # note"#),
        vec![vec![
            "A=1",
            "asperity",
            "render",
            "x.toml",
            "--set",
            "technique=\"pom\"",
            "-o",
            "out/a.png"
        ]]
    );
    assert_eq!(
        shell_words("Xvfb :57 -nolisten tcp & printf 'q' > /tmp/x.txt && scripts/test.sh"),
        vec![
            vec!["Xvfb", ":57", "-nolisten", "tcp"],
            vec!["printf", "q"],
            vec!["scripts/test.sh"]
        ]
    );
}

/// The fenced block that follows `heading` in `md`, without its fences.
fn block_after<'a>(md: &'a str, heading: &str) -> &'a str {
    let at = md.find(heading).unwrap_or_else(|| panic!("no `{heading}`"));
    let rest = &md[at..];
    let start = rest.find("```").expect("a code block");
    let rest = &rest[start..];
    let body = &rest[rest.find('\n').unwrap() + 1..];
    &body[..body.find("```").expect("its closing fence")]
}

#[test]
fn the_readme_is_a_front_page_with_generated_parts() {
    let readme = std::fs::read_to_string(Path::new(ROOT).join("README.md")).unwrap();
    let lines = readme.lines().count();
    assert!(lines <= 250, "README.md has {lines} lines");
    for topic in TOPICS {
        let file = format!("docs/{topic}.md");
        assert!(Path::new(ROOT).join(&file).is_file(), "{file} is missing");
        assert!(
            readme.contains(&format!("]({file}")),
            "README.md does not link {file}"
        );
    }
    // The technique table is `asperity techniques`'s output, verbatim.
    let out = Command::new(BIN).arg("techniques").output().unwrap();
    assert!(out.status.success());
    assert_eq!(
        block_after(&readme, "\n## Techniques\n"),
        String::from_utf8(out.stdout).unwrap(),
        "README.md's technique table differs from `asperity techniques`"
    );
    // The library example is the crate's doctest (which `cargo test --doc`
    // runs), without its hidden lines.
    let lib = std::fs::read_to_string(Path::new(ROOT).join("src/lib.rs")).unwrap();
    let doc: String = lib
        .lines()
        .filter_map(|l| l.strip_prefix("//!"))
        .map(|l| l.strip_prefix(' ').unwrap_or(l))
        .collect::<Vec<_>>()
        .join("\n");
    let doctest: String = block_after(&doc, "```")
        .lines()
        .filter(|l| !l.starts_with("# ") && *l != "#")
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(doctest.contains("measure(&renderer"), "{doctest}");
    assert_eq!(
        block_after(&readme, "\n## The library\n"),
        doctest,
        "README.md's library example differs from src/lib.rs's doctest"
    );
    // The contact sheet the README shows is committed.
    assert!(Path::new(ROOT).join("docs/contact-sheet.png").is_file());
}

/// docs/cli.md's table is the whole command line: every flag each
/// (sub)command's `--help` lists appears in one of that command's rows.
#[test]
fn the_cli_table_lists_every_flag_of_every_command() {
    let cli = std::fs::read_to_string(Path::new(ROOT).join("docs/cli.md")).unwrap();
    let spans: Vec<String> = extract(&cli)
        .into_iter()
        .filter(|s| s.inline)
        .map(|s| s.text)
        .collect();
    let top = help(&[]).unwrap();
    let mut missing = Vec::new();
    let mut commands: Vec<Vec<String>> = Vec::new();
    for sub in top.commands.iter().filter(|c| *c != "help") {
        let h = help(&[sub]).unwrap();
        let subs: Vec<&String> = h.commands.iter().filter(|c| *c != "help").collect();
        if subs.is_empty() {
            commands.push(vec![sub.clone()]);
        }
        for s in subs {
            commands.push(vec![sub.clone(), s.clone()]);
        }
    }
    for path in &commands {
        let path: Vec<&str> = path.iter().map(String::as_str).collect();
        let prefix = format!("asperity {} ", path.join(" "));
        let rows: Vec<&String> = spans
            .iter()
            .filter(|s| format!("{s} ").starts_with(&prefix))
            .collect();
        if rows.is_empty() {
            missing.push(format!("`asperity {}` has no row", path.join(" ")));
            continue;
        }
        for names in help(&path).unwrap().options {
            let global = names.iter().any(|n| top.flags.contains(n));
            let listed = rows.iter().any(|r| {
                r.split(|c: char| c.is_whitespace() || matches!(c, '[' | ']' | '|' | '='))
                    .any(|w| names.iter().any(|n| n == w))
            });
            if !global && !listed {
                missing.push(format!(
                    "`asperity {}` {}",
                    path.join(" "),
                    names.join(", ")
                ));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "docs/cli.md lacks:\n{}",
        missing.join("\n")
    );
}
