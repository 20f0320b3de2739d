# Local profile: `snakemake --workflow-profile workflow/profiles/local`
cores: all
printshellcmds: false
keep-going: false
rerun-triggers: [mtime, params, input, software-env, code]
