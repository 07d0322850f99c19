//! `asperity techniques`: the technique registry, as a table or JSON.

/// Runs `asperity techniques`.
pub fn run(json: bool) -> anyhow::Result<()> {
    if json {
        let list: Vec<serde_json::Value> = asperity::technique::REGISTRY
            .iter()
            .map(serde_json::to_value)
            .collect::<Result<_, _>>()?;
        println!("{}", serde_json::to_string_pretty(&list)?);
    } else {
        print!("{}", asperity::technique::classification_table());
    }
    Ok(())
}
