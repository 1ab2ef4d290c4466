version: !!binary AAAA
mode: *alias
