//! Build options: numbers given in the environment when the firmware is built, read at
//! compile time (a build with a value that is not a decimal number fails).

/// `text` as a decimal number.
pub const fn number(text: &str) -> u32 {
    let digits = text.as_bytes();
    assert!(
        !digits.is_empty(),
        "a build option must be a decimal number"
    );
    let mut value = 0u32;
    let mut k = 0;
    while k < digits.len() {
        assert!(
            digits[k].is_ascii_digit(),
            "a build option must be a decimal number"
        );
        value = value * 10 + (digits[k] - b'0') as u32;
        k += 1;
    }
    value
}
