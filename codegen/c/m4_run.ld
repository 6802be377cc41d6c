/* m4_run.ld -- memory map of QEMU's mps2-an386 (Cortex-M4F) for codegen/c/m4_run.c.
 * Code, constants, data and bss in the 4 MiB SSRAM at 0x00000000 (QEMU loads the ELF's
 * sections where they are linked, so .data needs no copy); stack at the top of the
 * 4 MiB SSRAM at 0x20000000. */
MEMORY
{
  CODE (rwx) : ORIGIN = 0x00000000, LENGTH = 4M
  RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(qs_reset)
__stack_top = ORIGIN(RAM) + LENGTH(RAM);
SECTIONS
{
  .vectors : { KEEP(*(.vectors)) } > CODE
  .text : { *(.text*) *(.rodata*) } > CODE
  .ARM.exidx : { *(.ARM.exidx*) } > CODE
  .data : { *(.data*) } > CODE
  .bss (NOLOAD) : { __bss_start = .; *(.bss*) *(COMMON) . = ALIGN(4); __bss_end = .; } > CODE
}
