	.file	"<string>"
	.section	.rodata.cst32,"aM",@progbits,32
	.p2align	5, 0x0
.LCPI0_0:
	.quad	5
	.quad	6
	.quad	7
	.quad	8
.LCPI0_1:
	.quad	1
	.quad	2
	.quad	3
	.quad	4
.LCPI0_4:
	.quad	0
	.quad	1
	.quad	2
	.quad	3
	.section	.rodata.cst8,"aM",@progbits,8
	.p2align	3, 0x0
.LCPI0_2:
	.quad	1
.LCPI0_3:
	.quad	16
.LCPI0_5:
	.quad	4
	.section	.ltext,"axl",@progbits
	.globl	_ZN8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE
	.p2align	4
	.type	_ZN8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE,@function
_ZN8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE:
	pushq	%rbp
	pushq	%r15
	pushq	%r14
	pushq	%r13
	pushq	%r12
	pushq	%rbx
	subq	$216, %rsp
	movq	296(%rsp), %rsi
	movq	%rdi, 56(%rsp)
	leaq	-2(%rsi), %rax
	movq	%rax, 120(%rsp)
	testq	%rax, %rax
	jle	.LBB0_23
	movq	288(%rsp), %rcx
	movq	304(%rsp), %rdi
	xorl	%r8d, %r8d
	testq	%rdx, %rdx
	movl	$0, %r10d
	movq	%rcx, %rbp
	movq	%rdi, %r13
	leaq	-2(%rdi), %rdi
	cmovgq	%r8, %rbp
	cmpq	$-1, %rdx
	cmovlq	%rcx, %r10
	testq	%rdi, %rdi
	cmovgq	%rdi, %r8
	movq	%r8, -40(%rsp)
	jle	.LBB0_23
	movq	376(%rsp), %r14
	movq	%rdi, -48(%rsp)
	movq	%rdx, %rdi
	movq	%r13, %r8
	movq	480(%rsp), %r15
	movq	%r13, %rax
	movq	512(%rsp), %rbx
	leaq	1(%rdx,%r10), %r9
	addq	%rdx, %r10
	vmovaps	%xmm3, %xmm13
	vmovaps	%xmm2, %xmm6
	vbroadcastss	%xmm0, %ymm2
	vbroadcastss	%xmm1, %ymm7
	vpxor	%xmm14, %xmm14, %xmm14
	vmovaps	%xmm0, 128(%rsp)
	sarq	$63, %rdi
	imulq	%rsi, %r8
	imulq	%rsi, %r9
	vbroadcastss	%xmm6, %ymm8
	vbroadcastss	%xmm13, %ymm9
	vmovaps	%xmm13, 144(%rsp)
	andq	%rdi, %rcx
	addq	%rdx, %rcx
	andq	%rdi, %r14
	andq	464(%rsp), %rdi
	movq	%r15, %r13
	movq	%r15, -16(%rsp)
	addq	%rdx, %rbx
	imulq	%rcx, %r8
	addq	%rdx, %r14
	movq	%rbx, 112(%rsp)
	imulq	384(%rsp), %r14
	addq	%rdx, %rdi
	imulq	472(%rsp), %rdi
	movq	%r8, -64(%rsp)
	movq	456(%rsp), %r8
	leaq	4(,%rdi,4), %r11
	imulq	%r15, %r11
	leaq	(%r8,%r11), %r15
	leaq	4(%r8,%r11), %r11
	movq	%r15, 40(%rsp)
	leaq	(,%rsi,4), %r15
	movq	%r11, -56(%rsp)
	leaq	-8(%r15,%rdi,4), %r12
	movq	%rsi, %rdi
	imulq	%r13, %r12
	imulq	%rcx, %rdi
	movq	%rax, %r13
	addq	%r8, %r12
	leaq	4(,%rcx,4), %r8
	leaq	-1(%rdx,%rbp), %rcx
	addq	%rdx, %rbp
	leaq	8(,%r10,4), %rdx
	movq	%rdi, %r11
	leaq	-8(%r15,%r14,4), %r10
	movq	-40(%rsp), %r15
	imulq	%rsi, %rdx
	imulq	%rsi, %r8
	imulq	%rsi, %rcx
	imulq	%rsi, %rbp
	leaq	4(,%rdi,4), %rsi
	leaq	8(,%r11,4), %rbx
	movq	392(%rsp), %rdi
	imulq	%r13, %r11
	imulq	%rax, %rsi
	imulq	%r13, %rbx
	leaq	-8(%r8), %rax
	imulq	%rdi, %r10
	addq	$-8, %rdx
	movq	%r11, -72(%rsp)
	movq	%rsi, -104(%rsp)
	leaq	4(,%r14,4), %rsi
	movq	%rbx, -112(%rsp)
	movq	368(%rsp), %rbx
	imulq	%r13, %rax
	imulq	%rdi, %rsi
	addq	%rbx, %r10
	leaq	(%rbx,%rsi), %r14
	leaq	4(%rbx,%rsi), %rdi
	leaq	-4(%r8), %rsi
	leaq	4(%r12,%r15,4), %rbx
	addq	$-12, %r8
	leaq	-8(,%rbp,4), %r12
	movq	%r14, 32(%rsp)
	movq	%r13, %r14
	imulq	%r13, %rsi
	movq	280(%rsp), %r13
	movq	%rdi, 16(%rsp)
	imulq	%r14, %r8
	imulq	%r14, %rdx
	imulq	%r14, %r12
	movq	%r14, -8(%rsp)
	addq	%r13, %rax
	addq	%r13, %rsi
	movq	%rax, -96(%rsp)
	leaq	4(,%r9,4), %rax
	addq	%r13, %r8
	addq	%r13, %rdx
	addq	%r13, %r12
	imulq	%r14, %rax
	movq	%rax, -88(%rsp)
	leaq	4(,%rcx,4), %rax
	movq	552(%rsp), %rcx
	imulq	%r14, %rax
	leaq	4(%rcx), %r9
	leaq	4(%rcx,%r15,4), %r11
	cmpq	%rbx, %r9
	movq	%rax, -80(%rsp)
	movq	392(%rsp), %rbx
	movq	%r9, -24(%rsp)
	setb	%al
	cmpq	%r11, -56(%rsp)
	setb	%cl
	andb	%al, %cl
	movq	480(%rsp), %rax
	shrq	$61, %rax
	andl	$1, %eax
	orb	%cl, %al
	leaq	4(%r10,%r15,4), %rcx
	cmpq	%rcx, %r9
	setb	%cl
	cmpq	%r11, %rdi
	leaq	4(%r8,%r15,4), %rdi
	setb	%r10b
	shrq	$61, %rbx
	andb	%cl, %r10b
	movq	-96(%rsp), %rcx
	andl	$1, %ebx
	orb	%r10b, %bl
	orb	%al, %bl
	leaq	8(%rcx,%r15,4), %rax
	movq	-104(%rsp), %rcx
	cmpq	%rax, %r9
	setb	%al
	leaq	(%r13,%rcx), %rbp
	movq	%r14, %rcx
	cmpq	%r11, %rbp
	setb	%r10b
	shrq	$61, %rcx
	andb	%al, %r10b
	leaq	4(%rsi,%r15,4), %rax
	movq	-112(%rsp), %rsi
	andl	$1, %ecx
	orb	%cl, %r10b
	orb	%bl, %r10b
	cmpq	%rax, %r9
	setb	%al
	leaq	4(%r13,%rsi), %rbx
	cmpq	%r11, %rbx
	setb	%sil
	andb	%al, %sil
	movq	-72(%rsp), %rax
	cmpq	%rdi, %r9
	leaq	4(%r13,%rax,4), %rdi
	setb	%al
	cmpq	%r11, %rdi
	movq	%rdi, 8(%rsp)
	setb	%dil
	andb	%al, %dil
	leaq	4(%rdx,%r15,4), %rax
	movq	-88(%rsp), %rdx
	orb	%sil, %dil
	cmpq	%rax, %r9
	movq	-48(%rsp), %rsi
	setb	%al
	leaq	4(%r13,%rdx), %rdx
	cmpq	%r11, %rdx
	movq	%rdx, (%rsp)
	setb	%dl
	andb	%al, %dl
	leaq	4(%r12,%r15,4), %rax
	movq	-80(%rsp), %r12
	orb	%dil, %dl
	movq	-104(%rsp), %rdi
	orb	%r10b, %dl
	cmpq	%rax, %r9
	setb	%al
	leaq	4(%r13,%r12), %r10
	cmpq	%r11, %r10
	setb	%r8b
	andb	%al, %r8b
	movq	-96(%rsp), %rax
	orb	%dl, %r8b
	movabsq	$9223372036854775792, %rdx
	leaq	8(%rdx), %r14
	movb	%r8b, -113(%rsp)
	leaq	4(%r13,%rdi), %r8
	andq	%r15, %r14
	cmpq	%r11, %r8
	leaq	4(%rax,%r15,4), %rax
	setb	%r11b
	movq	%r14, 96(%rsp)
	cmpq	%rax, %r9
	leaq	(%r13,%r12), %r9
	leaq	8(%r13,%rdi), %r12
	setb	%al
	shlq	$2, -16(%rsp)
	shlq	$2, -8(%rsp)
	movq	%r9, -80(%rsp)
	andb	%r11b, %al
	leaq	36(%r13,%rdi), %r11
	orb	%cl, %al
	leaq	-4(%r13,%rdi), %rcx
	movabsq	$.LCPI0_4, %rdi
	movb	%al, -114(%rsp)
	movq	-64(%rsp), %rax
	movq	%rcx, 24(%rsp)
	movabsq	$.LCPI0_2, %rcx
	vmovaps	(%rdi), %ymm3
	movq	%r15, %rdi
	vpbroadcastq	(%rcx), %ymm5
	movq	392(%rsp), %rcx
	andq	%rdx, %rdi
	orq	$12, %rdx
	andq	%r15, %rdx
	incq	%r15
	movq	%rdi, -32(%rsp)
	movq	%rdx, 80(%rsp)
	incq	%rdx
	movq	%r15, -104(%rsp)
	leaq	(%r13,%rax,4), %rax
	movq	%rdx, 72(%rsp)
	movq	%rax, -96(%rsp)
	movq	-112(%rsp), %rax
	shlq	$2, %rcx
	movq	%rcx, 104(%rsp)
	leaq	1(%r14), %rcx
	movq	%rcx, 88(%rsp)
	movq	552(%rsp), %rcx
	vmovups	%ymm3, 176(%rsp)
	addq	%r13, %rax
	movq	%rax, -64(%rsp)
	movq	-88(%rsp), %rax
	addq	%r13, %rax
	movq	%rax, -72(%rsp)
	leaq	1(%rdi), %rax
	movq	%rax, 48(%rsp)
	leaq	36(%rcx), %rax
	movq	%rax, 64(%rsp)
	movl	$1, %eax
	movq	%rax, -112(%rsp)
	jmp	.LBB0_3
	.p2align	4
.LBB0_22:
	movq	-16(%rsp), %rcx
	movq	-8(%rsp), %rax
	movq	104(%rsp), %rdx
	addq	%rcx, -56(%rsp)
	addq	%rcx, 40(%rsp)
	movq	-112(%rsp), %rcx
	addq	%rdx, 16(%rsp)
	addq	%rax, (%rsp)
	addq	%rax, 8(%rsp)
	addq	%rax, 24(%rsp)
	addq	%rax, -64(%rsp)
	addq	%rax, -96(%rsp)
	addq	%rax, -72(%rsp)
	addq	%rax, -80(%rsp)
	addq	%rdx, 32(%rsp)
	addq	%rax, %r10
	addq	%rax, %rbx
	addq	%rax, %r12
	addq	%rax, %r11
	addq	%rax, %r8
	addq	%rax, %rbp
	leaq	1(%rcx), %rax
	movq	%rax, -112(%rsp)
	cmpq	120(%rsp), %rcx
	je	.LBB0_23
.LBB0_3:
	cmpq	$16, %rsi
	movl	$1, %eax
	movq	%rbx, -88(%rsp)
	setl	%cl
	orb	-113(%rsp), %cl
	testb	$1, %cl
	jne	.LBB0_7
	movq	-56(%rsp), %rax
	movq	16(%rsp), %rdx
	movq	-24(%rsp), %rsi
	movq	-88(%rsp), %rdi
	movq	8(%rsp), %r9
	movq	(%rsp), %rbx
	movq	96(%rsp), %r14
	xorl	%ecx, %ecx
	.p2align	4
.LBB0_5:
	vmovups	(%r10,%rcx,4), %ymm11
	vaddps	(%rbx,%rcx,4), %ymm11, %ymm11
	vmovups	(%r9,%rcx,4), %ymm12
	vaddps	(%rdi,%rcx,4), %ymm12, %ymm12
	vmulps	%ymm2, %ymm11, %ymm11
	vaddps	(%rdx,%rcx,4), %ymm11, %ymm11
	vmulps	%ymm7, %ymm12, %ymm12
	vaddps	%ymm12, %ymm11, %ymm11
	vmovups	-8(%r12,%rcx,4), %ymm12
	vaddps	(%r12,%rcx,4), %ymm12, %ymm12
	vmulps	%ymm12, %ymm8, %ymm12
	vaddps	%ymm12, %ymm11, %ymm11
	vmulps	(%rax,%rcx,4), %ymm11, %ymm11
	vmovups	%ymm11, (%rsi,%rcx,4)
	addq	$8, %rcx
	cmpq	%rcx, %r14
	jne	.LBB0_5
	movq	88(%rsp), %rax
	cmpq	%r14, -48(%rsp)
	je	.LBB0_9
.LBB0_7:
	movq	552(%rsp), %rcx
	movq	24(%rsp), %rsi
	movq	-64(%rsp), %rdx
	movq	-104(%rsp), %r9
	movq	40(%rsp), %rdi
	leaq	(%rcx,%rax,4), %r14
	leaq	(%rsi,%rax,4), %r13
	leaq	(%rdx,%rax,4), %rcx
	movq	-96(%rsp), %rdx
	movq	-80(%rsp), %rsi
	subq	%rax, %r9
	leaq	(%rdi,%rax,4), %rdi
	leaq	(%rdx,%rax,4), %rbx
	movq	-72(%rsp), %rdx
	leaq	(%rsi,%rax,4), %r15
	movq	32(%rsp), %rsi
	leaq	(%rdx,%rax,4), %rdx
	leaq	(%rsi,%rax,4), %rsi
	xorl	%eax, %eax
	.p2align	4
.LBB0_8:
	vmovss	(%r15,%rax,4), %xmm11
	vaddss	(%rdx,%rax,4), %xmm11, %xmm11
	vmovss	(%rbx,%rax,4), %xmm12
	vaddss	(%rcx,%rax,4), %xmm12, %xmm12
	vmulss	%xmm0, %xmm11, %xmm11
	vaddss	(%rsi,%rax,4), %xmm11, %xmm11
	vmulss	%xmm1, %xmm12, %xmm12
	vaddss	%xmm12, %xmm11, %xmm11
	vmovss	(%r13,%rax,4), %xmm12
	vaddss	8(%r13,%rax,4), %xmm12, %xmm12
	vmulss	%xmm6, %xmm12, %xmm12
	vaddss	%xmm12, %xmm11, %xmm11
	vmulss	(%rdi,%rax,4), %xmm11, %xmm11
	vmovss	%xmm11, (%r14,%rax,4)
	incq	%rax
	cmpq	%rax, %r9
	jne	.LBB0_8
.LBB0_9:
	movq	-48(%rsp), %rsi
	movq	112(%rsp), %rcx
	movq	-112(%rsp), %rdx
	movq	-88(%rsp), %rbx
	movq	-104(%rsp), %r15
	movl	$1, %r9d
	cmpq	$4, %rsi
	leaq	(%rcx,%rdx), %r14
	movq	552(%rsp), %rcx
	setl	%al
	orb	-114(%rsp), %al
	testb	$1, %al
	jne	.LBB0_19
	vmovq	%r14, %xmm3
	cmpq	$16, %rsi
	jge	.LBB0_12
	movl	$1, %eax
	xorl	%r13d, %r13d
	jmp	.LBB0_16
	.p2align	4
.LBB0_12:
	movabsq	$.LCPI0_0, %rax
	movabsq	$.LCPI0_1, %rdx
	vpbroadcastq	%xmm3, %ymm14
	vmovaps	%xmm6, %xmm0
	vxorps	%xmm6, %xmm6, %xmm6
	xorl	%r13d, %r13d
	movabsq	$.LCPI0_3, %rdi
	vmovdqa	%xmm3, 160(%rsp)
	vmovdqa	(%rax), %ymm12
	vmovdqa	(%rdx), %ymm13
	movq	-32(%rsp), %rax
	movq	64(%rsp), %rdx
	.p2align	4
.LBB0_13:
	vpxor	%ymm14, %ymm13, %ymm15
	vpxor	%ymm14, %ymm12, %ymm4
	vmovups	-32(%r11,%r13,4), %ymm11
	vmovups	(%r11,%r13,4), %ymm10
	vpand	%ymm5, %ymm4, %ymm4
	vpand	%ymm5, %ymm15, %ymm15
	vpcmpeqq	%ymm6, %ymm15, %ymm15
	vpcmpeqq	%ymm6, %ymm4, %ymm4
	vpackssdw	%ymm4, %ymm15, %ymm4
	vextracti128	$1, %ymm4, %xmm15
	vpackssdw	%xmm15, %xmm4, %xmm15
	vpermq	$216, %ymm4, %ymm4
	vpshufd	$216, %xmm15, %xmm15
	vpmovzxwd	%xmm15, %ymm15
	vpslld	$31, %ymm15, %ymm15
	vmaskmovps	-32(%rdx,%r13,4), %ymm15, %ymm3
	vmaskmovps	(%rdx,%r13,4), %ymm15, %ymm15
	vsubps	%ymm11, %ymm3, %ymm3
	vsubps	%ymm10, %ymm15, %ymm15
	vmulps	%ymm3, %ymm9, %ymm3
	vmulps	%ymm15, %ymm9, %ymm15
	vaddps	%ymm3, %ymm11, %ymm3
	vaddps	%ymm15, %ymm10, %ymm15
	vblendvps	%ymm4, %ymm3, %ymm11, %ymm3
	vblendvps	%ymm4, %ymm15, %ymm10, %ymm4
	vmovups	%ymm3, -32(%r11,%r13,4)
	vmovups	%ymm4, (%r11,%r13,4)
	vpbroadcastq	(%rdi), %ymm4
	addq	$16, %r13
	vpaddq	%ymm4, %ymm12, %ymm12
	vpaddq	%ymm4, %ymm13, %ymm13
	cmpq	%r13, %rax
	jne	.LBB0_13
	vmovaps	%xmm0, %xmm6
	vmovaps	144(%rsp), %xmm13
	vmovaps	128(%rsp), %xmm0
	vmovdqa	160(%rsp), %xmm3
	vpxor	%xmm14, %xmm14, %xmm14
	cmpq	%rax, %rsi
	je	.LBB0_22
	movq	48(%rsp), %r9
	testb	$12, -40(%rsp)
	movq	-32(%rsp), %r13
	movq	%r9, %rax
	je	.LBB0_19
.LBB0_16:
	vpbroadcastq	%xmm3, %ymm11
	vmovq	%rax, %xmm3
	movq	-24(%rsp), %rax
	movq	80(%rsp), %rdx
	movabsq	$.LCPI0_5, %rdi
	vpbroadcastq	%xmm3, %ymm3
	vpaddq	176(%rsp), %ymm3, %ymm12
	.p2align	4
.LBB0_17:
	vpxor	%ymm11, %ymm12, %ymm3
	vmovups	(%r8,%r13,4), %xmm4
	vpand	%ymm5, %ymm3, %ymm3
	vpcmpeqq	%ymm14, %ymm3, %ymm3
	vextracti128	$1, %ymm3, %xmm10
	vpackssdw	%xmm10, %xmm3, %xmm3
	vmaskmovps	(%rax,%r13,4), %xmm3, %xmm10
	vsubps	%xmm4, %xmm10, %xmm10
	vmulps	%xmm10, %xmm9, %xmm10
	vaddps	%xmm4, %xmm10, %xmm10
	vblendvps	%xmm3, %xmm10, %xmm4, %xmm3
	vpbroadcastq	(%rdi), %ymm4
	vmovups	%xmm3, (%r8,%r13,4)
	addq	$4, %r13
	vpaddq	%ymm4, %ymm12, %ymm12
	cmpq	%r13, %rdx
	jne	.LBB0_17
	movq	72(%rsp), %r9
	cmpq	%rdx, %rsi
	jne	.LBB0_19
	jmp	.LBB0_22
	.p2align	4
.LBB0_21:
	vmovss	%xmm11, (%rbp,%r9,4)
	incq	%r9
	cmpq	%r9, %r15
	je	.LBB0_22
.LBB0_19:
	vmovss	(%rbp,%r9,4), %xmm11
	movl	%r9d, %eax
	xorl	%r14d, %eax
	testb	$1, %al
	jne	.LBB0_21
	vmovss	(%rcx,%r9,4), %xmm3
	vsubss	%xmm11, %xmm3, %xmm3
	vmulss	%xmm3, %xmm13, %xmm3
	vaddss	%xmm3, %xmm11, %xmm11
	jmp	.LBB0_21
.LBB0_23:
	movq	56(%rsp), %rax
	movq	$0, (%rax)
	xorl	%eax, %eax
	addq	$216, %rsp
	popq	%rbx
	popq	%r12
	popq	%r13
	popq	%r14
	popq	%r15
	popq	%rbp
	vzeroupper
	retq
.Lfunc_end0:
	.size	_ZN8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE, .Lfunc_end0-_ZN8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE

	.globl	_ZN7cpython8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE
	.p2align	4
	.type	_ZN7cpython8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE,@function
_ZN7cpython8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE:
	.cfi_startproc
	pushq	%rbp
	.cfi_def_cfa_offset 16
	pushq	%r15
	.cfi_def_cfa_offset 24
	pushq	%r14
	.cfi_def_cfa_offset 32
	pushq	%r13
	.cfi_def_cfa_offset 40
	pushq	%r12
	.cfi_def_cfa_offset 48
	pushq	%rbx
	.cfi_def_cfa_offset 56
	subq	$584, %rsp
	.cfi_def_cfa_offset 640
	.cfi_offset %rbx, -56
	.cfi_offset %r12, -48
	.cfi_offset %r13, -40
	.cfi_offset %r14, -32
	.cfi_offset %r15, -24
	.cfi_offset %rbp, -16
	leaq	160(%rsp), %r14
	xorl	%ebx, %ebx
	movq	%rsi, %rdi
	leaq	168(%rsp), %r15
	leaq	176(%rsp), %r12
	leaq	184(%rsp), %r13
	leaq	192(%rsp), %rbp
	leaq	200(%rsp), %r10
	leaq	208(%rsp), %r11
	movabsq	$.const.plane_rows, %rsi
	leaq	232(%rsp), %r8
	movl	$10, %edx
	movl	$10, %ecx
	leaq	224(%rsp), %r9
	xorl	%eax, %eax
	pushq	%r14
	.cfi_adjust_cfa_offset 8
	pushq	%r15
	.cfi_adjust_cfa_offset 8
	pushq	%r12
	.cfi_adjust_cfa_offset 8
	pushq	%r13
	.cfi_adjust_cfa_offset 8
	pushq	%rbp
	.cfi_adjust_cfa_offset 8
	pushq	%r10
	.cfi_adjust_cfa_offset 8
	pushq	%r11
	.cfi_adjust_cfa_offset 8
	leaq	272(%rsp), %r10
	pushq	%r10
	.cfi_adjust_cfa_offset 8
	movabsq	$PyArg_UnpackTuple, %r10
	callq	*%r10
	addq	$64, %rsp
	.cfi_adjust_cfa_offset -64
	vxorps	%xmm0, %xmm0, %xmm0
	vmovups	%ymm0, 272(%rsp)
	vmovups	%ymm0, 336(%rsp)
	vmovups	%ymm0, 240(%rsp)
	vmovups	%ymm0, 296(%rsp)
	vmovups	%ymm0, 360(%rsp)
	testl	%eax, %eax
	je	.LBB1_19
	movabsq	$_ZN08NumbaEnv8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE, %rax
	cmpq	$0, (%rax)
	je	.LBB1_20
	movq	232(%rsp), %rdi
	movabsq	$PyNumber_Long, %rbp
	vzeroupper
	callq	*%rbp
	movq	%rax, %r14
	movabsq	$Py_DecRef, %rbx
	movabsq	$PyLong_AsLongLong, %rax
	testq	%r14, %r14
	je	.LBB1_21
	movq	%r14, %rdi
	callq	*%rax
	movq	%r14, %rdi
	movq	%rax, %r12
	callq	*%rbx
	movabsq	$PyErr_Occurred, %r15
	callq	*%r15
	testq	%rax, %rax
	jne	.LBB1_22
.LBB1_4:
	movq	224(%rsp), %rdi
	vxorps	%xmm0, %xmm0, %xmm0
	movabsq	$NRT_adapt_ndarray_from_python, %rax
	leaq	496(%rsp), %rsi
	vmovups	%ymm0, 528(%rsp)
	vmovups	%ymm0, 496(%rsp)
	vmovups	%ymm0, 552(%rsp)
	vzeroupper
	callq	*%rax
	cmpq	$4, 520(%rsp)
	setne	%cl
	testl	%eax, %eax
	setne	%r14b
	orb	%cl, %r14b
	cmpb	$1, %r14b
	je	.LBB1_23
	testb	%r14b, %r14b
	jne	.LBB1_22
.LBB1_6:
	movq	536(%rsp), %rcx
	movq	528(%rsp), %rax
	movq	544(%rsp), %rdx
	movq	216(%rsp), %rdi
	movq	496(%rsp), %r13
	vxorps	%xmm0, %xmm0, %xmm0
	leaq	400(%rsp), %rsi
	vmovups	%ymm0, 432(%rsp)
	vmovups	%ymm0, 400(%rsp)
	vmovups	%ymm0, 456(%rsp)
	movq	%rcx, 144(%rsp)
	movq	552(%rsp), %rcx
	movq	%rax, 152(%rsp)
	movabsq	$NRT_adapt_ndarray_from_python, %rax
	movq	%rdx, 136(%rsp)
	movq	%rcx, 128(%rsp)
	vzeroupper
	callq	*%rax
	cmpq	$4, 424(%rsp)
	setne	%cl
	testl	%eax, %eax
	setne	%r14b
	orb	%cl, %r14b
	jne	.LBB1_25
	testb	%r14b, %r14b
	jne	.LBB1_31
.LBB1_8:
	movq	432(%rsp), %rdx
	movq	440(%rsp), %rcx
	movq	400(%rsp), %rax
	movq	208(%rsp), %rdi
	vxorps	%xmm0, %xmm0, %xmm0
	leaq	240(%rsp), %rsi
	vmovups	%ymm0, 272(%rsp)
	vmovups	%ymm0, 240(%rsp)
	vmovups	%ymm0, 296(%rsp)
	movq	%rdx, 120(%rsp)
	movq	%rcx, 112(%rsp)
	movq	448(%rsp), %rdx
	movq	456(%rsp), %rcx
	movq	%rax, 16(%rsp)
	movabsq	$NRT_adapt_ndarray_from_python, %rax
	movq	%rdx, 104(%rsp)
	movq	%rcx, 96(%rsp)
	vzeroupper
	callq	*%rax
	cmpq	$4, 264(%rsp)
	setne	%cl
	testl	%eax, %eax
	setne	%r14b
	orb	%cl, %r14b
	jne	.LBB1_26
	testb	%r14b, %r14b
	jne	.LBB1_30
.LBB1_10:
	movq	272(%rsp), %rdx
	movq	280(%rsp), %rcx
	movq	240(%rsp), %rax
	movq	200(%rsp), %rdi
	movq	%r12, 88(%rsp)
	movabsq	$PyNumber_Float, %r12
	movq	%r13, 8(%rsp)
	movq	%rdx, 80(%rsp)
	movq	%rcx, 72(%rsp)
	movq	288(%rsp), %rdx
	movq	296(%rsp), %rcx
	movq	%rax, (%rsp)
	movq	%rdx, 64(%rsp)
	movq	%rcx, 56(%rsp)
	callq	*%r12
	movabsq	$PyFloat_AsDouble, %r14
	movq	%rax, %rdi
	movq	%rax, %r13
	callq	*%r14
	movq	%r13, %rdi
	vmovsd	%xmm0, 48(%rsp)
	callq	*%rbx
	callq	*%r15
	testq	%rax, %rax
	jne	.LBB1_29
	movq	192(%rsp), %rdi
	callq	*%r12
	movq	%rax, %rdi
	movq	%rax, %r13
	callq	*%r14
	movq	%r13, %rdi
	vmovsd	%xmm0, 40(%rsp)
	callq	*%rbx
	callq	*%r15
	testq	%rax, %rax
	jne	.LBB1_29
	movq	184(%rsp), %rdi
	callq	*%r12
	movq	%rax, %rdi
	movq	%rax, %r13
	callq	*%r14
	movq	%r13, %rdi
	vmovsd	%xmm0, 32(%rsp)
	callq	*%rbx
	callq	*%r15
	testq	%rax, %rax
	jne	.LBB1_29
	movq	176(%rsp), %rdi
	callq	*%rbp
	testq	%rax, %rax
	je	.LBB1_27
	movq	%rax, %rbp
	movq	%rax, %rdi
	movabsq	$PyLong_AsLongLong, %rax
	callq	*%rax
	movq	%rbp, %rdi
	movq	%rax, %r13
	callq	*%rbx
	callq	*%r15
	testq	%rax, %rax
	jne	.LBB1_29
.LBB1_15:
	movq	168(%rsp), %rdi
	callq	*%r12
	movq	%rax, %rdi
	movq	%rax, %rbp
	callq	*%r14
	movq	%rbp, %rdi
	vmovsd	%xmm0, 24(%rsp)
	callq	*%rbx
	callq	*%r15
	testq	%rax, %rax
	jne	.LBB1_29
	movq	160(%rsp), %rdi
	vxorps	%xmm0, %xmm0, %xmm0
	leaq	336(%rsp), %rsi
	movabsq	$NRT_adapt_ndarray_from_python, %rax
	vmovups	%ymm0, 336(%rsp)
	vmovups	%ymm0, 360(%rsp)
	vzeroupper
	callq	*%rax
	testl	%eax, %eax
	jne	.LBB1_28
	cmpq	$4, 360(%rsp)
	jne	.LBB1_28
	vmovsd	48(%rsp), %xmm0
	vmovsd	40(%rsp), %xmm1
	vmovsd	32(%rsp), %xmm2
	vmovsd	24(%rsp), %xmm3
	movq	336(%rsp), %rbp
	movq	368(%rsp), %rax
	vcvtsd2ss	%xmm0, %xmm0, %xmm0
	vcvtsd2ss	%xmm1, %xmm1, %xmm1
	vcvtsd2ss	%xmm2, %xmm2, %xmm2
	vcvtsd2ss	%xmm3, %xmm3, %xmm3
	subq	$304, %rsp
	.cfi_adjust_cfa_offset 304
	movq	368(%rsp), %rdx
	movq	360(%rsp), %rdi
	movq	%rax, 280(%rsp)
	movabsq	$_ZN8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE, %rax
	movq	%r13, 240(%rsp)
	movq	%rdx, 200(%rsp)
	movq	384(%rsp), %rdx
	movq	%rdi, 208(%rsp)
	movq	376(%rsp), %rdi
	movq	%rdx, 184(%rsp)
	movq	408(%rsp), %rdx
	movq	%rdi, 192(%rsp)
	movq	400(%rsp), %rdi
	movq	%rdx, 112(%rsp)
	movq	424(%rsp), %rdx
	movq	%rdi, 120(%rsp)
	movq	416(%rsp), %rdi
	movq	%rdx, 96(%rsp)
	movq	440(%rsp), %rdx
	movq	%rdi, 104(%rsp)
	movq	432(%rsp), %rdi
	movq	%rdx, 24(%rsp)
	movq	456(%rsp), %rdx
	movq	%rdi, 32(%rsp)
	movq	448(%rsp), %rdi
	movq	%rdx, 8(%rsp)
	movq	392(%rsp), %rdx
	movq	%rdi, 16(%rsp)
	leaq	696(%rsp), %rdi
	callq	*%rax
	addq	$304, %rsp
	.cfi_adjust_cfa_offset -304
	movq	8(%rsp), %rdi
	movabsq	$NRT_decref, %rbx
	callq	*%rbx
	movq	16(%rsp), %rdi
	callq	*%rbx
	movq	(%rsp), %rdi
	callq	*%rbx
	movq	%rbp, %rdi
	callq	*%rbx
	movabsq	$_Py_NoneStruct, %rbx
	movabsq	$Py_IncRef, %rax
	movq	%rbx, %rdi
	callq	*%rax
.LBB1_19:
	movq	%rbx, %rax
	addq	$584, %rsp
	.cfi_def_cfa_offset 56
	popq	%rbx
	.cfi_def_cfa_offset 48
	popq	%r12
	.cfi_def_cfa_offset 40
	popq	%r13
	.cfi_def_cfa_offset 32
	popq	%r14
	.cfi_def_cfa_offset 24
	popq	%r15
	.cfi_def_cfa_offset 16
	popq	%rbp
	.cfi_def_cfa_offset 8
	vzeroupper
	retq
.LBB1_20:
	.cfi_def_cfa_offset 640
	movabsq	$PyExc_RuntimeError, %rdi
	movabsq	$".const.missing Environment: _ZN08NumbaEnv8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE", %rsi
	movabsq	$PyErr_SetString, %rax
	vzeroupper
	callq	*%rax
	xorl	%ebx, %ebx
	jmp	.LBB1_19
.LBB1_21:
	xorl	%r12d, %r12d
	movabsq	$PyErr_Occurred, %r15
	callq	*%r15
	testq	%rax, %rax
	je	.LBB1_4
	jmp	.LBB1_22
.LBB1_23:
	movabsq	$PyExc_TypeError, %rdi
	movabsq	$".const.can't unbox array from PyObject into native value.  The object maybe of a different type", %rsi
	movabsq	$PyErr_SetString, %rax
	callq	*%rax
	testb	%r14b, %r14b
	je	.LBB1_6
.LBB1_22:
	xorl	%ebx, %ebx
	jmp	.LBB1_19
.LBB1_25:
	movabsq	$PyExc_TypeError, %rdi
	movabsq	$".const.can't unbox array from PyObject into native value.  The object maybe of a different type", %rsi
	movabsq	$PyErr_SetString, %rax
	callq	*%rax
	testb	%r14b, %r14b
	je	.LBB1_8
	jmp	.LBB1_31
.LBB1_26:
	movabsq	$PyExc_TypeError, %rdi
	movabsq	$".const.can't unbox array from PyObject into native value.  The object maybe of a different type", %rsi
	movabsq	$PyErr_SetString, %rax
	callq	*%rax
	testb	%r14b, %r14b
	je	.LBB1_10
	jmp	.LBB1_30
.LBB1_27:
	xorl	%r13d, %r13d
	callq	*%r15
	testq	%rax, %rax
	je	.LBB1_15
	jmp	.LBB1_29
.LBB1_28:
	movabsq	$PyExc_TypeError, %rdi
	movabsq	$".const.can't unbox array from PyObject into native value.  The object maybe of a different type", %rsi
	movabsq	$PyErr_SetString, %rax
	callq	*%rax
.LBB1_29:
	movq	(%rsp), %rdi
	movabsq	$NRT_decref, %rax
	callq	*%rax
	movq	8(%rsp), %r13
.LBB1_30:
	movq	16(%rsp), %rdi
	movabsq	$NRT_decref, %rax
	callq	*%rax
.LBB1_31:
	movabsq	$NRT_decref, %rax
	movq	%r13, %rdi
	callq	*%rax
	xorl	%ebx, %ebx
	jmp	.LBB1_19
.Lfunc_end1:
	.size	_ZN7cpython8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE, .Lfunc_end1-_ZN7cpython8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE
	.cfi_endproc

	.globl	cfunc._ZN8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE
	.p2align	4
	.type	cfunc._ZN8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE,@function
cfunc._ZN8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE:
	subq	$312, %rsp
	vmovups	400(%rsp), %ymm5
	vmovups	488(%rsp), %ymm6
	vmovaps	320(%rsp), %xmm4
	movq	544(%rsp), %rcx
	movq	584(%rsp), %rsi
	movq	336(%rsp), %rax
	movq	%rdi, %rdx
	movq	$0, 304(%rsp)
	leaq	304(%rsp), %rdi
	movq	%rsi, 280(%rsp)
	movq	%rcx, 240(%rsp)
	vmovups	%ymm6, 184(%rsp)
	vmovups	%ymm5, 96(%rsp)
	movq	%rax, 32(%rsp)
	movabsq	$_ZN8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE, %rax
	vmovups	%xmm4, 16(%rsp)
	movq	%r9, 8(%rsp)
	vzeroupper
	callq	*%rax
	movq	304(%rsp), %rax
	addq	$312, %rsp
	retq
.Lfunc_end2:
	.size	cfunc._ZN8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE, .Lfunc_end2-cfunc._ZN8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE

	.weak	NRT_decref
	.p2align	4
	.type	NRT_decref,@function
NRT_decref:
	.cfi_startproc
	testq	%rdi, %rdi
	je	.LBB3_2
	#MEMBARRIER
	lock		decq	(%rdi)
	je	.LBB3_3
.LBB3_2:
	retq
.LBB3_3:
	movabsq	$NRT_MemInfo_call_dtor, %rax
	#MEMBARRIER
	jmpq	*%rax
.Lfunc_end3:
	.size	NRT_decref, .Lfunc_end3-NRT_decref
	.cfi_endproc

	.type	.const.plane_rows,@object
	.section	.lrodata,"al",@progbits
.const.plane_rows:
	.asciz	"plane_rows"
	.size	.const.plane_rows, 11

	.type	_ZN08NumbaEnv8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE,@object
	.comm	_ZN08NumbaEnv8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE,8,8
	.type	".const.missing Environment: _ZN08NumbaEnv8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE",@object
	.p2align	4, 0x0
".const.missing Environment: _ZN08NumbaEnv8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE":
	.asciz	"missing Environment: _ZN08NumbaEnv8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE"
	.size	".const.missing Environment: _ZN08NumbaEnv8__main__10plane_rowsB2v1B38c8tJTIeFIjxB2IKSgI4CrvQClQZ6FczSBAA_3dEx5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedE5ArrayIfLi3E1C7mutable7alignedEfffxf5ArrayIfLi1E1C7mutable7alignedE", 232

	.type	".const.can't unbox array from PyObject into native value.  The object maybe of a different type",@object
	.p2align	4, 0x0
".const.can't unbox array from PyObject into native value.  The object maybe of a different type":
	.asciz	"can't unbox array from PyObject into native value.  The object maybe of a different type"
	.size	".const.can't unbox array from PyObject into native value.  The object maybe of a different type", 89

	.section	".note.GNU-stack","",@progbits
